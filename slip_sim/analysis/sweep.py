"""Parameter sweeps: fixed points, stability, CoT and speed over a grid of configuration values.

A sweep is a grid of *axes*: configuration keys (``--range KEY=START:STOP:N``, the keys ``--set``
takes) and, for constrained studies, target values (``--target QUANTITY=START:STOP:N``). At each grid
point it solves for the fixed point, optionally

- with *free* parameters and *targets* (:mod:`slip_sim.analysis.constrained`): e.g. free ``hip_torque``
  and ``damping_ratio`` with ``mean_speed=1`` and ``cost_of_transport=0.13`` (thesis Figs 3.2-3.8);
- with a *minimisation* over one more key (``--minimize QUANTITY --over KEY=START:STOP:N``): the key is
  scanned (with continuation), the constrained fixed point solved at each value, and the smallest
  objective among the converged (``--stable``: and stable, max|eig| < 1) solutions refined by bisection
  towards the edge of the admissible set or by golden section inside it (``--refine`` steps); e.g. the
  minimum CoT over stable (tau, zeta) at a fixed mean speed (Figs 2.3-2.6).

**Continuation.** Points along the first axis form a chain: each point starts Newton from the previous
point's solution (falling back to the configured guess if that fails). Chains (one per combination of
the other axes, or ``--chain-length`` points each) are independent tasks, which is what runs in
parallel; the result of every point is a pure function of the arguments, so the process pool, the
Dask cluster and this process give identical numbers.
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from slip_sim.analysis import grid
from slip_sim.analysis.constrained import ModelFactory, PointSolution, quantity, solve_point, summary
from slip_sim.analysis.return_map import FixedPointError
from slip_sim.analysis.store import floats, to_float
from slip_sim.config import ConfigError

GOLDEN = (math.sqrt(5.0) - 1.0) / 2.0


@dataclass(frozen=True)
class SweepSpec:
    """Everything that determines a sweep's results (and nothing that does not)."""

    command: str
    model: str
    config_text: str
    config_source: str
    sets: tuple[tuple[str, object], ...]
    section_names: tuple[str, ...]
    section_in_degrees: tuple[bool, ...]
    base_guess: tuple[float, ...]  # section (internal units), then the free values (user units)
    axes: tuple[grid.Axis, ...]
    axis_kinds: tuple[str, ...]  # "key" or "target"
    free: tuple[str, ...] = ()
    targets: tuple[tuple[str, float], ...] = ()
    minimize: str | None = None
    over: grid.Axis | None = None
    stable_only: bool = False
    refine: int = 8
    engine: str = "accurate"
    engine_label: str = "accurate"  # the engine with its scheme ("fast (rk8)"), in the rows and the study
    chain_length: int = 0  # 0: the whole first axis

    # grid ------------------------------------------------------------------------------------
    @property
    def shape(self) -> tuple[int, ...]:
        return tuple(a.size for a in self.axes)

    @property
    def size(self) -> int:
        return int(np.prod(self.shape)) if self.axes else 1

    def multi_index(self, index: int) -> tuple[int, ...]:
        out = []
        for n in self.shape:
            out.append(index % n)
            index //= n
        return tuple(out)

    def axis_values(self, index: int) -> dict[str, float]:
        return {a.name: a.values[i] for a, i in zip(self.axes, self.multi_index(index), strict=True)}

    def point(self, index: int) -> tuple[dict[str, object], tuple[tuple[str, float], ...]]:
        """(configuration values, targets) at grid point ``index``."""
        values: dict[str, object] = {}
        targets = list(self.targets)
        for axis, kind, i in zip(self.axes, self.axis_kinds, self.multi_index(index), strict=True):
            if kind == "key":
                values[axis.name] = axis.values[i]
            else:
                targets.append((axis.name, axis.values[i]))
        return values, tuple(targets)

    def chains(self) -> list[list[int]]:
        if not self.axes:
            return [[0]]
        first = self.axes[0].size
        step = self.chain_length if self.chain_length > 0 else first
        out: list[list[int]] = []
        for outer in range(self.size // first):
            for start in range(0, first, step):
                out.append([outer * first + i for i in range(start, min(start + step, first))])
        return out

    def factory(self) -> ModelFactory:
        return ModelFactory(self.model, self.config_text, self.sets, self.engine)

    # columns ---------------------------------------------------------------------------------
    def axis_column(self, axis: grid.Axis, kind: str) -> str:
        return axis.name if kind == "key" else f"target_{axis.name}"

    def columns(self) -> list[str]:
        cols = ["index", *(self.axis_column(a, k) for a, k in zip(self.axes, self.axis_kinds, strict=True))]
        cols += ["status", "reason", "newton_iterations", "residual"]
        if self.over is not None:
            cols.append(self.over.name)
        cols += list(self.free)
        cols += [f"fp_{name}" for name in self.section_names]
        cols += ["max_abs_eigenvalue", "stable"]
        if len(self.section_names) == 2:
            cols += ["contraction", "area_ratio"]
        for i in range(len(self.section_names)):
            cols += [f"eig{i + 1}_re", f"eig{i + 1}_im"]
        cols += ["cost_of_transport", "mean_speed", "stride_time", "stride_length", "hip_work"]
        if self.minimize is not None:
            cols += ["objective", "scan_points", "admissible_points", "bound"]
        cols += ["engine", "carry"]
        return cols

    def study(self) -> dict[str, Any]:
        """The identity of the study (``study.json``): everything that changes a result."""
        return {
            "command": self.command, "model": self.model,
            "config_sha256": hashlib.sha256(self.config_text.encode()).hexdigest(),
            "set": [[k, v] for k, v in self.sets],
            "guess": list(self.base_guess),
            "axes": [dict(a.as_json(), kind=k) for a, k in zip(self.axes, self.axis_kinds, strict=True)],
            "free": list(self.free), "targets": [[k, v] for k, v in self.targets],
            "minimize": self.minimize, "over": self.over.as_json() if self.over else None,
            "stable_only": self.stable_only, "refine": self.refine if self.minimize else None,
            "engine": self.engine_label, "chain_length": self.chain_length,
        }


@dataclass(frozen=True)
class PointTask:
    spec: SweepSpec
    index: int
    carry: tuple[float, ...] | None


@dataclass
class PointOutcome:
    index: int
    row: dict[str, object]
    carry: tuple[float, ...] | None
    evaluations: int = 0


@dataclass
class _Trial:
    value: float
    solution: PointSolution | None
    objective: float = math.nan
    reason: str = ""

    @property
    def converged(self) -> bool:
        return self.solution is not None


@dataclass
class _Solver:
    """Solves one grid point's fixed points (counting them), trying each guess in turn."""

    spec: SweepSpec
    factory: ModelFactory
    targets: tuple[tuple[str, float], ...]
    evaluations: int = 0
    reasons: list[str] = field(default_factory=list)

    def solve(self, values: Mapping[str, object], guesses: Sequence[tuple[float, ...]]) -> PointSolution | None:
        tried: list[tuple[float, ...]] = []
        for guess in guesses:
            if guess in tried:
                continue
            tried.append(guess)
            self.evaluations += 1
            try:
                return solve_point(self.factory, values, guess, self.spec.free, self.targets)
            except FixedPointError as exc:
                self.reasons.append(str(exc))
            except ConfigError as exc:
                self.reasons.append(str(exc))
                return None
        return None


def objective(name: str, solution: PointSolution) -> float:
    numbers = summary(solution)
    if name in numbers:
        return numbers[name]
    return quantity(name, solution.sim, solution.fixed_point.section, solution.fixed_point.stride)


def _admissible(spec: SweepSpec, solution: PointSolution | None) -> bool:
    if solution is None:
        return False
    return (not spec.stable_only) or solution.fixed_point.max_abs_eigenvalue < 1.0


def _minimize(spec: SweepSpec, solver: _Solver, values: dict[str, object], start: tuple[float, ...]
              ) -> tuple[_Trial | None, dict[str, object], tuple[float, ...] | None]:
    """Scan ``spec.over`` with continuation, then refine the best admissible solution."""
    assert spec.over is not None and spec.minimize is not None
    over, name = spec.over, spec.minimize
    base = spec.base_guess
    trials: list[_Trial] = []
    guess = start
    first: tuple[float, ...] | None = None
    for value in over.values:
        solution = solver.solve({**values, over.name: value}, [guess, base])
        trial = _Trial(value, solution)
        if solution is not None:
            guess = solution.unknowns()
            first = first or guess
            trial.objective = objective(name, solution)
        trials.append(trial)
    admissible = [i for i, t in enumerate(trials) if _admissible(spec, t.solution)]
    info: dict[str, object] = {"scan_points": sum(t.converged for t in trials), "admissible_points": len(admissible)}
    if not admissible:
        return None, info, first
    best_i = min(admissible, key=lambda i: trials[i].objective)
    best = trials[best_i]
    bound = "interior"
    neighbours = [i for i in (best_i - 1, best_i + 1) if 0 <= i < len(trials)]
    outside = [i for i in neighbours if i not in admissible]
    if len(neighbours) < 2 and not outside:
        bound = "scan_end"
    for i in outside:
        other = trials[i]
        if other.converged and not other.objective < best.objective:
            continue  # the objective grows towards this edge
        inside_v, outside_v = best.value, other.value
        guess = best.solution.unknowns()  # type: ignore[union-attr]
        edge_best = best
        for _ in range(spec.refine):
            mid = 0.5 * (inside_v + outside_v)
            solution = solver.solve({**values, over.name: mid}, [guess])
            if _admissible(spec, solution):
                assert solution is not None
                inside_v, guess = mid, solution.unknowns()
                trial = _Trial(mid, solution, objective(name, solution))
                if trial.objective < edge_best.objective:
                    edge_best = trial
            else:
                outside_v = mid
        if edge_best.objective <= best.objective:
            best = edge_best
            bound = "stability_edge" if other.converged else "no_solution_edge"
    if bound == "interior" and len(neighbours) == 2 and not outside and spec.refine > 0:
        best = _golden(spec, solver, values, trials[best_i - 1], best, trials[best_i + 1])
    return best, info | {"bound": bound}, first


def _golden(spec: SweepSpec, solver: _Solver, values: dict[str, object], left: _Trial, mid: _Trial,
            right: _Trial) -> _Trial:
    """Golden-section refinement of an interior minimum bracketed by ``left`` and ``right``."""
    assert spec.over is not None and spec.minimize is not None
    a, b = left.value, right.value
    best = mid
    guess = mid.solution.unknowns()  # type: ignore[union-attr]
    cache: dict[float, float] = {}

    def f(v: float) -> float:
        nonlocal best
        if v in cache:
            return cache[v]
        solution = solver.solve({**values, spec.over.name: v}, [guess])  # type: ignore[union-attr]
        out = objective(spec.minimize, solution) if _admissible(spec, solution) else math.inf  # type: ignore[arg-type]
        if solution is not None and out < best.objective:
            best = _Trial(v, solution, out)
        cache[v] = out
        return out

    c, d = b - GOLDEN * (b - a), a + GOLDEN * (b - a)
    fc, fd = f(c), f(d)
    for _ in range(max(0, spec.refine - 2)):
        if fc < fd:
            b, d, fd = d, c, fc
            c = b - GOLDEN * (b - a)
            fc = f(c)
        else:
            a, c, fc = c, d, fd
            d = a + GOLDEN * (b - a)
            fd = f(d)
    return best


def evaluate_point(task: PointTask) -> PointOutcome:
    """One grid point: its (constrained, possibly minimised) fixed point and the row to store."""
    spec = task.spec
    values, targets = spec.point(task.index)
    solver = _Solver(spec, spec.factory(), targets)
    start = task.carry if task.carry is not None else spec.base_guess
    row: dict[str, object] = {"index": task.index, "engine": spec.engine_label}
    for axis, kind in zip(spec.axes, spec.axis_kinds, strict=True):
        row[spec.axis_column(axis, kind)] = spec.axis_values(task.index)[axis.name]
    solution: PointSolution | None
    if spec.minimize is not None:
        best, info, first = _minimize(spec, solver, values, start)
        row.update(info)
        solution = best.solution if best is not None else None
        if best is not None and spec.over is not None:
            row[spec.over.name] = best.value
            row["objective"] = best.objective
        carry = first if first is not None else task.carry
        failure = "no admissible solution in the scan" + (" (stable ones required)" if spec.stable_only else "")
    else:
        solution = solver.solve(values, [start, spec.base_guess])
        carry = solution.unknowns() if solution is not None else task.carry
        failure = "no fixed point"
    if solution is None:
        row["status"] = "failed"
        row["reason"] = failure + (f": {solver.reasons[-1]}" if solver.reasons else "")
    else:
        row.update(solution_row(spec, solution))
    row["carry"] = list(carry) if carry is not None else None
    return PointOutcome(task.index, row, carry, solver.evaluations)


def solution_row(spec: SweepSpec, solution: PointSolution) -> dict[str, object]:
    fp = solution.fixed_point
    row: dict[str, object] = {"status": "ok", "reason": "", "newton_iterations": solution.iterations,
                              "residual": float(solution.residual)}
    row.update(solution.free_values)
    for name, deg, value in zip(spec.section_names, spec.section_in_degrees, fp.section, strict=True):
        row[f"fp_{name}"] = grid.internal_to_user(deg, float(value))
    numbers = summary(solution)
    row.update(numbers)
    row["stable"] = numbers["max_abs_eigenvalue"] < 1.0
    order = np.argsort(-np.abs(fp.eigenvalues), kind="stable")
    for i, j in enumerate(order):
        row[f"eig{i + 1}_re"] = float(fp.eigenvalues[j].real)
        row[f"eig{i + 1}_im"] = float(fp.eigenvalues[j].imag)
    return row


# coordinator ----------------------------------------------------------------------------------


class ChainScheduler:
    """Turns finished points into the next point of their chain, skipping points already stored."""

    def __init__(self, spec: SweepSpec, stored: Mapping[int, Mapping[str, str]]) -> None:
        self.spec = spec
        self.stored = stored
        self.chains = spec.chains()
        self.chain_of = {index: (c, k) for c, chain in enumerate(self.chains) for k, index in enumerate(chain)}

    def _next(self, chain: int, position: int, carry: tuple[float, ...] | None) -> list[PointTask]:
        indices = self.chains[chain]
        while position < len(indices):
            index = indices[position]
            row = self.stored.get(index)
            if row is None:
                return [PointTask(self.spec, index, carry)]
            carry = floats(row.get("carry")) or carry
            position += 1
        return []

    def initial(self) -> list[PointTask]:
        out: list[PointTask] = []
        for c in range(len(self.chains)):
            out.extend(self._next(c, 0, None))
        return out

    def follow(self, outcome: PointOutcome) -> list[PointTask]:
        chain, position = self.chain_of[outcome.index]
        return self._next(chain, position + 1, outcome.carry)

    def runnable(self) -> int:
        return sum(any(i not in self.stored for i in chain) for chain in self.chains)


# reading results back -------------------------------------------------------------------------

TEXT_COLUMNS = ("status", "reason", "engine", "bound")


def typed_rows(rows: Iterable[Mapping[str, str]]) -> list[dict[str, Any]]:
    """Stored rows with numbers as floats (NaN for empty), text as text, without the carry."""
    out = []
    for row in rows:
        typed: dict[str, Any] = {}
        for key, text in row.items():
            if key == "carry":
                continue
            if key in TEXT_COLUMNS:
                typed[key] = text
            elif key == "index":
                typed[key] = int(text)
            elif key == "stable":
                typed[key] = None if text == "" else text == "1"
            else:
                typed[key] = to_float(text)
        out.append(typed)
    return out


def stable_band(xs: Sequence[float], eig: Sequence[float]) -> list[tuple[float, float]]:
    """Intervals of x where max|eig| < 1, the ends interpolated linearly between grid points."""
    bands: list[tuple[float, float]] = []
    start: float | None = None
    for i, (x, e) in enumerate(zip(xs, eig, strict=True)):
        ok = math.isfinite(e) and e < 1.0
        prev_ok = i > 0 and math.isfinite(eig[i - 1]) and eig[i - 1] < 1.0
        if ok and not prev_ok:
            if i > 0 and math.isfinite(eig[i - 1]):
                start = xs[i - 1] + (1.0 - eig[i - 1]) * (x - xs[i - 1]) / (e - eig[i - 1])
            else:
                start = x
        if prev_ok and not ok and start is not None:
            end = xs[i - 1] + (1.0 - eig[i - 1]) * (x - xs[i - 1]) / (e - eig[i - 1]) if math.isfinite(e) else xs[i - 1]
            bands.append((start, end))
            start = None
    if start is not None:
        bands.append((start, xs[-1]))
    return bands


def summarise(spec: SweepSpec, rows: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """Counts, and along the first axis (for each combination of the others): the stable band, the
    smallest max|eig| and contraction, and (minimisation) the smallest objective."""
    ok = [r for r in rows if r.get("status") == "ok"]
    out: dict[str, Any] = {
        "points": spec.size, "converged": len(ok), "stable": sum(bool(r.get("stable")) for r in ok),
    }
    if not spec.axes:
        return out
    first = spec.axis_column(spec.axes[0], spec.axis_kinds[0])
    others = [spec.axis_column(a, k) for a, k in zip(spec.axes[1:], spec.axis_kinds[1:], strict=True)]
    lines: list[dict[str, Any]] = []
    groups: dict[tuple[float, ...], list[Mapping[str, Any]]] = {}
    for r in rows:
        groups.setdefault(tuple(r[c] for c in others), []).append(r)
    for key, group in groups.items():
        group = sorted(group, key=lambda r: r["index"])
        xs = [r[first] for r in group]
        eig = [r.get("max_abs_eigenvalue", math.nan) if r.get("status") == "ok" else math.nan for r in group]
        line: dict[str, Any] = {"at": dict(zip(others, key, strict=True)), "stable_band": stable_band(xs, eig)}
        finite = [(e, x) for e, x in zip(eig, xs, strict=True) if math.isfinite(e)]
        if finite:
            e, x = min(finite)
            line["min_max_abs_eigenvalue"] = {"value": e, first: x}
        contraction = [(r["contraction"], r[first]) for r in group
                       if r.get("status") == "ok" and math.isfinite(r.get("contraction", math.nan))]
        if contraction:
            c, x = min(contraction)
            line["min_contraction"] = {"value": c, first: x}
        if spec.minimize is not None:
            best = [(r["objective"], r[first], r) for r in group if r.get("status") == "ok"]
            keys = (*spec.free, *((spec.over.name,) if spec.over is not None else ()))
            if best:
                value, x, r = min(best, key=lambda t: t[0])
                line["min_objective"] = {"value": value, first: x, **{k: r[k] for k in keys}}
        lines.append(line)
    out["along"] = first
    out["lines"] = lines
    return out


@dataclass
class SweepRun:
    """What :func:`run_sweep` did."""

    rows: list[dict[str, Any]]
    computed: int
    reused: int
    evaluations: int
    runner: str


def run_sweep(spec: SweepSpec, store: Any, *, workers: int | None = None, scheduler: str | None = None,
              progress: Any = None) -> SweepRun:
    """Every grid point not yet in ``store`` (a :class:`slip_sim.analysis.store.ResultStore`, opened),
    appended as it finishes."""
    from slip_sim.analysis.parallel import drive, make_runner

    scheduler_ = ChainScheduler(spec, store.rows)
    reused = len(store.rows)
    tasks = scheduler_.initial()
    runner = make_runner(workers, scheduler, scheduler_.runnable())
    counts = {"computed": 0, "evaluations": 0}

    def on_result(task: PointTask, outcome: PointOutcome) -> list[PointTask]:
        store.add([outcome.row])
        counts["computed"] += 1
        counts["evaluations"] += outcome.evaluations
        if progress is not None:
            progress.update(1)
        return scheduler_.follow(outcome)

    description = runner.description
    drive(runner, evaluate_point, tasks, on_result)
    store.finish()
    return SweepRun(typed_rows(store.sorted_rows()), counts["computed"], reused, counts["evaluations"], description)
