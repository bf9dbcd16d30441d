"""The thesis's checked numbers: for each, the thesis's printed value, an independent implementation's
value (the reference), the tolerance we hold ours to, and how ours is computed (a fixed point of a shipped
configuration). :func:`check_case` evaluates one; ``slip-check`` prints the table. The numbers and their
sources are listed in docs/conventions.md.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

from slip_sim.analysis.reports import fixed_point_report
from slip_sim.analysis.return_map import FixedPointError, find_fixed_point
from slip_sim.closed_loop import registry
from slip_sim.config import config_dir, load_config

Report = dict[str, Any]


@dataclass(frozen=True)
class Check:
    """One checked number. ``kind`` "close": |ours - reference| <= tolerance (relative if ``relative``);
    "above": ours > reference (e.g. an unstable orbit's max |eigenvalue| > 1)."""

    quantity: str
    extract: Callable[[Report], float]
    thesis: str
    reference: float
    tolerance: float
    relative: bool = False
    kind: str = "close"

    def passed(self, ours: float) -> bool:
        if not math.isfinite(ours):
            return False
        if self.kind == "above":
            return ours > self.reference
        scale = abs(self.reference) if self.relative else 1.0
        return abs(ours - self.reference) <= self.tolerance * scale


@dataclass(frozen=True)
class Case:
    """One configuration whose fixed point provides several checks."""

    title: str
    config: str
    overrides: dict[str, object] = field(default_factory=dict)
    checks: tuple[Check, ...] = ()


def fp(name: str) -> Callable[[Report], float]:
    return lambda r: float(r["fixed_point"][name])


def key(name: str) -> Callable[[Report], float]:
    return lambda r: float(r[name])


def speed_error(report: Report) -> float:
    """The mean speed minus the commanded speed v_cmd of the report's configuration (m/s): the speed
    regulator's steady-state error, which the thesis says is zero (the speed settles exactly at v_cmd)."""
    return float(report["mean_speed"]) - float(load_config(report["config"]).control.commanded_speed)


def eig_sorted(index: int) -> Callable[[Report], float]:
    """Real parts of the eigenvalues sorted by decreasing real part."""
    return lambda r: sorted((re for re, _ in r["eigenvalues"]), reverse=True)[index]


def singular(index: int) -> Callable[[Report], float]:
    return lambda r: float(r["singular_values"][index])


def _fixed_point_checks(
    names: Sequence[str], thesis: Sequence[str], reference: Sequence[float], eig_thesis: str, eig_ref: float,
    tol: float = 1e-3, eig_tol: float = 0.005,
) -> tuple[Check, ...]:
    checks = [
        Check(f"{name}*", fp(name), t, ref, tol, relative=True)
        for name, t, ref in zip(names, thesis, reference, strict=True)
    ]
    checks.append(Check("max |eig|", key("max_abs_eigenvalue"), eig_thesis, eig_ref, eig_tol))
    return tuple(checks)


TRUNK = ("speed_mps", "velocity_angle_deg", "trunk_angle_deg", "trunk_rate_deg_s")
BIPED = (
    "speed_mps", "velocity_angle_deg", "left_leg_angle_deg", "right_leg_angle_deg",
    "right_leg_rate_deg_s", "trunk_angle_deg", "trunk_rate_deg_s",
)

# A table: the cases are alike in shape (title, configuration, checks), as rows are.
CASES: tuple[Case, ...] = (
    Case(
        "actuated-SLIP, Fig 3.1 (k_rel 11.224, beta 65 deg, tau 0.2236, zeta 0.5923)",
        "actuated_slip.yaml",
        checks=(
            Check("v*", fp("speed"), "0.9706", 0.970605, 1e-5),
            Check("delta* (rad)", fp("velocity_angle_rad"), "0.1607", 0.160691, 1e-5),
            Check("eigenvalue 1", eig_sorted(0), "-", 0.71988, 1e-4),
            Check("eigenvalue 2", eig_sorted(1), "-", -0.71919, 1e-4),
            Check("singular value 1", singular(0), "-", 0.8891, 1e-4),
            Check("singular value 2", singular(1), "-", 0.5823, 1e-4),
            Check("contraction r (eq 3.4)", key("contraction"), "-", 0.5648, 1e-4),
            Check("cost of transport", key("cost_of_transport"), "-", 0.2200, 1e-4),
            Check("mean forward speed", key("mean_speed"), "-", 0.89997, 1e-4),
        ),
    ),
    Case(
        "Trunk-SLIP case (d), Table 4.2 / Fig 4.5",
        "trunk_slip_case_d.yaml",
        checks=_fixed_point_checks(TRUNK, ("4.78", "15.30", "12.83", "-7.72"), (4.7846, 15.288, 12.824, -7.732),
                                   "~0.9", 0.927),
    ),
    Case(
        "Trunk-SLIP case (c), Table 4.2",
        "trunk_slip_case_c.yaml",
        checks=_fixed_point_checks(TRUNK, ("4.74", "16.1", "13.8", "14.0"), (4.7423, 16.080, 13.783, 14.069),
                                   "~0.9", 0.917),
    ),
    Case(
        "Trunk-SLIP combined feedback, eq 4.17 (printed gains; see docs/conventions.md, errata)",
        "trunk_slip_case_combined.yaml",
        checks=_fixed_point_checks(TRUNK, ("4.83", "13.64", "12.32", "-3.51"), (4.8575, 12.895, 12.116, -3.378),
                                   "-", 0.898),
    ),
    Case(
        "Trunk-SLIP case (a), proprioceptive flight reset, printed theta_r 143 deg",
        "trunk_slip_case_a.yaml",
        checks=(Check("max |eig| (unstable)", key("max_abs_eigenvalue"), "> 1", 1.0, 0.0, kind="above"),),
    ),
    Case(
        "Trunk-SLIP case (b), proprioceptive flight reset, printed theta_r 143 deg",
        "trunk_slip_case_b.yaml",
        checks=(Check("max |eig| (unstable)", key("max_abs_eigenvalue"), "> 1", 1.0, 0.0, kind="above"),),
    ),
    Case(
        "Trunk-SLIP case (a), proprioceptive flight reset, theta_r 143.22 (c's orbit)",
        "trunk_slip_case_a.yaml",
        overrides={"leg_reference_deg": 143.22},
        checks=(Check("max |eig| (unstable)", key("max_abs_eigenvalue"), "> 1", 1.0, 0.0, kind="above"),),
    ),
    Case(
        "Trunk-SLIP case (b), proprioceptive flight reset, theta_r 144.18 (d's orbit)",
        "trunk_slip_case_b.yaml",
        overrides={"leg_reference_deg": 144.18},
        checks=(Check("max |eig| (unstable)", key("max_abs_eigenvalue"), "> 1", 1.0, 0.0, kind="above"),),
    ),
    Case(
        "biped, Table 5.1 as printed (k 10 kN/m), alpha_r -10 deg, phi_des 120 deg",
        "biped_table51.yaml",
        checks=_fixed_point_checks(BIPED, ("-",) * 7, (3.6638, 11.026, 120.780, 97.784, 300.07, 17.797, 80.59),
                                   "-", 0.763, eig_tol=0.01),
    ),
    Case(
        "biped default (k 22 kN/m), real-time layer, Table 5.2(a) gains",
        "biped.yaml",
        checks=(
            *_fixed_point_checks(
                BIPED,
                ("3.74", "18.34", "112.69", "107.65", "100.21", "13.52", "-15.73"),
                (4.0192, 11.873, 111.776, 97.992, 190.93, 9.295, 41.57),
                "-", 0.915, eig_tol=0.01,
            ),
            Check("mean speed (m/s)", key("mean_speed"), "-", 4.05, 0.001, relative=True),
        ),
    ),
    Case(
        "biped (k 22 kN/m) + flight speed feedback k_vf 3, v_des 3.45 (Table 5.2(b) structure)",
        "biped_speed_feedback.yaml",
        checks=_fixed_point_checks(
            BIPED, ("3.72", "21.57", "112.49", "110.82", "59.35", "14.46", "-1.59"),
            (3.8395, 13.225, 111.361, 99.979, 171.54, 9.547, 36.72), "-", 0.758, eig_tol=0.01,
        ),
    ),
    Case(
        "biped (k 22 kN/m) + speed feedback + transition regulator (event-to-event layer)",
        "biped_transition.yaml",
        checks=_fixed_point_checks(
            BIPED, ("3.73", "21.62", "112.53", "110.96", "58.11", "14.50", "-1.20"),
            (3.8395, 13.225, 111.361, 99.979, 171.54, 9.547, 36.72), "-", 0.391, eig_tol=0.01,
        ),
    ),
    Case(
        "biped (k 22 kN/m) + all three layers, speed regulator v_cmd 3.70, k_i 0.15",
        "biped_speed_regulator.yaml",
        checks=(Check("mean speed - v_cmd (m/s)", speed_error, "0", 0.0, 1e-4),),
    ),
)


def evaluate(case: Case) -> tuple[Report | None, str]:
    """The fixed-point report of a case, or None and the reason."""
    config = load_config(config_dir() / case.config, overrides=case.overrides)
    sim = registry.build(config)
    try:
        result = find_fixed_point(sim.stride, registry.to_internal(sim, config.guess))
    except FixedPointError as exc:
        return None, str(exc)
    return fixed_point_report(config, sim, result), ""


@dataclass(frozen=True)
class CheckRow:
    """One evaluated check (the keys of ``slip-check --json``)."""

    case: str
    quantity: str
    thesis: str
    reference: float
    ours: float
    tolerance: float
    relative: bool
    kind: str
    ok: bool
    note: str
    seconds: float


def select(only: str | None = None) -> list[Case]:
    """The cases whose title contains ``only`` (case-insensitive); all cases when ``only`` is None."""
    return [c for c in CASES if only is None or only.lower() in c.title.lower()]


def check_case(case: Case) -> list[CheckRow]:
    """Evaluate one case: a row per check (a case without a fixed point: NaN rows with the reason, not raised)."""
    start = time.perf_counter()
    report, reason = evaluate(case)
    elapsed = time.perf_counter() - start
    rows = []
    for check in case.checks:
        ours = check.extract(report) if report is not None else math.nan
        rows.append(CheckRow(case.title, check.quantity, check.thesis, check.reference, ours, check.tolerance,
                             check.relative, check.kind, check.passed(ours), reason, elapsed))
    return rows
