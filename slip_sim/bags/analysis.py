"""Per-stride analysis from a bag alone (topics only, no model): what a hardware bag with the same
schema also supports.

Hip work is recomputed from the recorded hip torques and angles: the torque in ``/slip/joint_states``
at tick k was held over (t_{k-1}, t_k], so the work of each hip over that period is exactly
``u_k (q_k - q_{k-1})`` (q the hip angle; the one-leg models: ticks in stance only). Cost of transport
= hip work / (m g stride length), with the weight from the configuration stored in the bag when present.
Every model's run is read through its layout (:mod:`slip_sim.bags.layouts`); the defaults are the biped's.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from slip_msgs_py import biped_wire as wire
from slip_msgs_py.topics import STRIDE
from slip_sim.analysis.empirical import (
    EmpiricalError,
    EmpiricalReturnMap,
    Recovery,
    SteadyState,
    fit_return_map,
    recoveries,
    steady_state,
)
from slip_sim.analysis.survival import GroundSteps
from slip_sim.bags.decode import JointStates
from slip_sim.bags.layouts import RunLayout, layout
from slip_sim.models.biped import Biped  # section_of: the 7 physical section entries of a state

#: the ground step's name among a recovery's perturbation entries
GROUND_STEP = "ground_step"

BIPED = layout("biped")

#: the biped's stride-table section keys (the layouts: :mod:`slip_sim.bags.layouts`)
SECTION_KEYS = BIPED.section_keys


@dataclass
class StrideRecord:
    """One row of the per-stride table (``slip-bag analyze``)."""

    index: int
    time: float  # s, the section (left touchdown) ending the stride
    section: dict[str, float]
    stride_time: float
    stride_length: float
    mean_speed: float
    hip_work: float  # J, from recorded torques and hip angles
    hip_work_simulator: float  # J, as the simulator reported it
    cost_of_transport: float
    trunk_reference_deg: float
    landing_angle_reference_deg: float
    desired_speed: float
    ground_step: float = 0.0  # the step put into the ground at this section's foot (m; 0: none)


def check_biped_layout(messages: Sequence[Any], topic: str) -> None:
    """:class:`~slip_msgs_py.biped_wire.WireError` unless every message has the biped's layout
    (:meth:`~slip_sim.bags.layouts.RunLayout.check`)."""
    BIPED.check(messages, topic)


def section_of(state: list[float]) -> dict[str, float]:
    """The section entries of a biped 10-state in the units of :data:`SECTION_KEYS`."""
    return BIPED.table_section(Biped.section_of(np.array(state)))


def hip_work_series(states: JointStates, layout: RunLayout = BIPED) -> tuple[np.ndarray, np.ndarray]:
    """(stamps in ns, cumulative hip work in J or the model's unit) from consecutive joint_states messages."""
    hips = [layout.state_names.index(name) for name in layout.hip_joints]
    stamps = np.asarray(states.stamp, dtype=np.int64)
    q = states.position[:, hips]
    u = states.effort[:, hips]
    dq = np.diff(q, axis=0)
    dq = (dq + math.pi) % (2 * math.pi) - math.pi  # hip angles are wrapped
    if layout.stance_joint is not None:  # the torque acts in stance only: ticks in stance at both ends
        contact = states.position[:, layout.state_names.index(layout.stance_joint)] > 0.5
        dq = dq * (contact[1:] & contact[:-1])[:, None]
    steps = np.diff(stamps)
    if len(steps):  # a recording gap (a run directory's, between segments): no work counted across it
        dq = dq * (steps <= 1.5 * np.median(steps))[:, None]
    work = np.concatenate([[0.0], np.cumsum(np.sum(u[1:] * dq, axis=1))])
    return stamps, work


def stride_table(strides: list[Any], states: JointStates, weight: float | None,
                 layout: RunLayout = BIPED) -> list[StrideRecord]:
    """One row per stride event (``states``: the run's joint states in ``layout``'s joint order);
    ``weight`` (N, m g) for the cost of transport (NaN without it).
    :class:`~slip_msgs_py.biped_wire.WireError` for stride events without that layout."""
    layout.check(strides, STRIDE.name)
    stamps, work = hip_work_series(states, layout)
    rows: list[StrideRecord] = []
    previous_work = 0.0
    previous_index: int | None = None
    for msg in strides:
        fields = layout.fields(msg)
        t = wire.stamp_ns(msg.header.stamp)
        # the stride ends inside the tick (t_{k-1}, t_k]; work up to the section = work at t_k minus
        # the rest of that tick, which the simulator's own value accounts for exactly
        k = int(np.searchsorted(stamps, t))
        w_end = float(work[min(k, len(work) - 1)])
        trunk_reference, landing_angle, desired_speed = layout.references(msg)
        length = fields["stride_length"]
        index = int(fields["stride_index"])
        # after a stride lost in a recording gap, the work since the last recorded one is not this stride's
        work_done = w_end - previous_work if previous_index is None or index == previous_index + 1 else math.nan
        rows.append(StrideRecord(
            index, t * 1e-9, layout.table_section(layout.section(msg)), fields["stride_time"],
            length, fields["mean_speed"], work_done, fields["hip_work"],
            work_done / (weight * length) if weight else math.nan,
            math.degrees(trunk_reference), math.degrees(landing_angle), desired_speed,
            fields.get(wire.GROUND_STEP_FIELD, 0.0),
        ))
        previous_work, previous_index = w_end, index
    return rows


def as_dicts(rows: list[StrideRecord]) -> list[dict[str, Any]]:
    """The rows as plain dicts (the ``strides`` of the JSON report)."""
    return [asdict(r) for r in rows]


#: The return-map coordinates of a biped bag (SI): the 7 physical section entries, then the controller
#: state carried across strides (the landing angle set at the last liftoff, the desired speed after the
#: stride layer's update; constant ones are dropped by the fit). Other models: their layout's map_names.
MAP_NAMES = BIPED.map_names
PERTURBED = BIPED.perturbed


@dataclass
class SectionSeries:
    """The section state of every stride, in the coordinates of :data:`MAP_NAMES`."""

    times: np.ndarray  # s, sim time of each section
    sections: np.ndarray  # (strides, len(MAP_NAMES)), SI
    perturbations: np.ndarray  # same shape: what was added at each section (0 if none)
    #: the stride index of each section (None: consecutive); a stride lost between two recorder
    #: segments leaves a gap, and no stride pair is formed across it
    stride_index: np.ndarray | None = None
    names: tuple[str, ...] = MAP_NAMES  # the coordinates (a layout's map_names)
    #: the step put into the ground at each section's foot (0 if none; None: no such field recorded): the
    #: stride from that section lands on the new level, so it is no sample of the flat-ground map
    ground_steps: np.ndarray | None = None

    def disturbances(self) -> tuple[np.ndarray, np.ndarray, tuple[str, ...]]:
        """(sections, perturbations, names) with the ground step as one more coordinate when the run has
        one (its section value 0, the neighbourhood does not bound it): what the steady state and the
        recoveries see, so a step counts as a perturbation of its section."""
        steps = self.ground_steps
        if steps is None or not np.any(steps != 0.0):
            return self.sections, self.perturbations, self.names
        zeros = np.zeros((len(self.sections), 1))
        return (np.hstack([self.sections, zeros]), np.hstack([self.perturbations, steps.reshape(-1, 1)]),
                (*self.names, GROUND_STEP))

    def pair_index(self) -> np.ndarray | None:
        """The stride index with a gap after every ground step: no map pair is formed across one."""
        steps = self.ground_steps
        if steps is None or not np.any(steps != 0.0):
            return self.stride_index
        base = self.stride_index if self.stride_index is not None else np.arange(len(self.sections))
        return np.asarray(base) + np.concatenate([[0], np.cumsum(steps[:-1] != 0.0)])


def section_series(strides: list[Any], desired_speed_updates: dict[int, float],
                   layout: RunLayout = BIPED) -> SectionSeries:
    """The section state of every stride event, in the coordinates of ``layout.map_names``.

    ``desired_speed_updates`` (stamp ns -> m/s) are the stride layer's answers to each stride event:
    the desired speed in the next stride, which is the controller state the biped's map carries."""
    layout.check(strides, STRIDE.name)
    rows, perturbations, times, indices, steps = [], [], [], [], []
    for msg in strides:
        stamp = wire.stamp_ns(msg.header.stamp)
        rows.append([*layout.section(msg), *layout.carried(msg, desired_speed_updates)])
        fields = layout.fields(msg)
        p = [0.0] * len(layout.map_names)
        for name, index in layout.perturbed.items():
            p[index] = fields.get(name, 0.0)
        perturbations.append(p)
        times.append(stamp * 1e-9)
        indices.append(int(fields["stride_index"]))
        steps.append(fields.get(wire.GROUND_STEP_FIELD, 0.0))
    return SectionSeries(np.array(times), np.array(rows, dtype=float), np.array(perturbations, dtype=float),
                         np.array(indices), layout.map_names, np.array(steps, dtype=float))


@dataclass
class Stability:
    """What the stride sections of a run say about its stability."""

    steady: SteadyState | None
    return_map: EmpiricalReturnMap | None
    recoveries: list[Recovery]
    problems: list[str]  # why an estimate is missing
    center: np.ndarray | None = None  # the fixed point recoveries are measured from (MAP_NAMES, SI)

    def center_section(self, layout: RunLayout = BIPED) -> dict[str, float] | None:
        """``center`` in the units of the stride table's section keys (degrees) for tables and plots."""
        if self.center is None:
            return None
        return layout.table_section(self.center[:len(layout.section_keys)])


def stability(series: SectionSeries, bootstrap: int = 400) -> Stability:
    """Steady state, empirical return map (near the steady state when one was found) and recoveries."""
    problems: list[str] = []
    steady: SteadyState | None = None
    fit: EmpiricalReturnMap | None = None
    sections, perturbations, names = series.disturbances()
    try:
        steady = steady_state(sections, names, perturbations=perturbations)
    except EmpiricalError as exc:
        problems.append(f"steady state: {exc}")
    if steady is not None and len(names) > len(series.names):  # back to the map's coordinates
        steady = SteadyState(steady.first, steady.last, steady.mean[:-1], steady.spread[:-1])
    try:
        fit = fit_return_map(series.sections, series.names, series.perturbations,
                             center=None if steady is None else steady.mean, bootstrap=bootstrap,
                             stride_index=series.pair_index())
    except EmpiricalError as exc:
        problems.append(f"return map: {exc}")
    if fit is not None and not fit.identifiable:
        problems.append(f"return map: max|eig| is not identifiable from these strides ({fit.not_identifiable}); "
                        "excite more directions (slip-bringup --perturb-count 8 --perturb-every 8, docs/bags.md) "
                        "and read the recovery strides, which do not depend on it")
    center = steady.mean if steady is not None else None
    if fit is not None:  # the fitted map's fixed point: better than a steady stretch between dense perturbations
        fitted = dict(zip(fit.names, fit.fixed_point, strict=True))
        center = np.array([fitted.get(n, m) for n, m in zip(series.names, series.sections.mean(axis=0), strict=True)])
    extended = None if center is None else np.concatenate([center, np.zeros(len(names) - len(series.names))])
    found = (recoveries(sections, names, list(series.times), perturbations, extended)
             if extended is not None else [])
    return Stability(steady, fit, found, problems, center)


def model_series(sim: Any, fixed_section: np.ndarray, series: SectionSeries,
                 engine: Any = None) -> tuple[SectionSeries, str]:
    """The model's own sections under the bag's perturbations, in the bag's coordinates (``series.names``).

    From the model's fixed point, the perturbation the bag recorded at section k is added at section k
    and the model's stride map (continuous control; on the stepped ground where the bag recorded a
    ground step at section k) gives section k+1, for as many sections as the bag
    has. Fed to :func:`stability`, it shows what the bag's *estimator* makes of the model itself with
    the same excitation, which separates a difference of plant (the 1 kHz hold, ROS) from a bias of the
    estimate. ``engine``: whose strides (``stride(section, terrain=)``; default ``sim``'s own). Returns the
    series (shorter if the model falls) and the fall reason ("" if none)."""
    found = layout(series_model(series))
    stepped = GroundSteps(sim, [] if series.ground_steps is None else series.ground_steps.tolist(), engine)
    x = np.array(fixed_section, dtype=float)
    rows, times, t = [], [], 0.0
    reason = ""
    for k in range(len(series.sections)):
        for index in found.perturbed.values():
            x[index] += series.perturbations[k, index]
        rows.append([*x[:len(found.section_names)], *_carried(sim, x)] if found.carried_names else list(x))
        times.append(t)
        if k == len(series.sections) - 1:
            break
        result = stepped(x)
        if result.fell:
            reason = result.fall_reason or "fell"
            break
        t += result.stride_time
        x = np.array(result.section, dtype=float)
    count = len(rows)
    steps = None if series.ground_steps is None else series.ground_steps[:count].copy()
    return SectionSeries(np.array(times), np.array(rows, dtype=float), series.perturbations[:count].copy(),
                         names=series.names, ground_steps=steps), reason


def series_model(series: SectionSeries) -> str:
    """The model whose layout has the coordinates of ``series``."""
    from slip_sim.bags.layouts import LAYOUTS

    return next(model for model in LAYOUTS if layout(model).map_names == series.names)


def _carried(sim: Any, x: np.ndarray) -> list[float]:
    """The biped's carried controller state at its internal section ``x``: the landing angle in effect
    and the desired speed (the speed regulator's integral, when the section carries it)."""
    names = tuple(sim.section_names)
    controller = sim.controller
    base = controller.references
    landing = x[names.index("landing_angle_deg")] if "landing_angle_deg" in names else base.landing_angle
    desired = (controller.speed.commanded_speed + controller.speed.gain * x[names.index("speed_integral_mps")]
               if "speed_integral_mps" in names else base.desired_speed)
    return [float(landing), float(desired)]
