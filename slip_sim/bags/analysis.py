"""Per-stride analysis from a bag alone (topics only, no model): what a hardware bag with the same
schema also supports.

Hip work is recomputed from the recorded hip torques and angles: the torque in ``/slip/joint_states``
at tick k was held over (t_{k-1}, t_k], so the work of each hip over that period is exactly
``u_k (q_k - q_{k-1})`` (q the hip angle). Cost of transport = hip work / (m g stride length), with
the weight from the configuration stored in the bag when present.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from slip_msgs_py import biped_wire as wire
from slip_sim.analysis.empirical import (
    EmpiricalError,
    EmpiricalReturnMap,
    Recovery,
    SteadyState,
    fit_return_map,
    recoveries,
    steady_state,
)
from slip_sim.bags.decode import JointStates
from slip_sim.bags.topics import STRIDE_TOPIC
from slip_sim.models.biped import Biped  # section_of: the 7 physical section entries of a state

SECTION_KEYS = ("speed_mps", "velocity_angle_deg", "left_leg_angle_deg", "right_leg_angle_deg",
                "right_leg_rate_deg_s", "trunk_angle_deg", "trunk_rate_deg_s")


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


def check_biped_layout(messages: Sequence[Any], topic: str) -> None:
    """:class:`~slip_msgs_py.biped_wire.WireError` naming ``topic`` and the message unless every message
    starts with the biped's joint names and has a finite position and velocity for each, as a
    Trunk-SLIP or actuated-SLIP run's messages do not."""
    n = len(wire.STATE_NAMES)
    for i, msg in enumerate(messages):
        if tuple(msg.name[:n]) != wire.STATE_NAMES:
            raise wire.WireError(f"{topic} message {i}: expected the biped joint names {list(wire.STATE_NAMES)}, "
                                 f"got {list(msg.name)[:20]}")
        if min(len(msg.position), len(msg.velocity)) < n:
            raise wire.WireError(f"{topic} message {i}: position or velocity shorter than the {n} names")
        if not (np.isfinite(msg.position[:n]).all() and np.isfinite(msg.velocity[:n]).all()):
            raise wire.WireError(f"{topic} message {i}: a position or velocity is NaN or infinite")


def section_of(state: list[float]) -> dict[str, float]:
    """The section entries of a 10-state in the units of :data:`SECTION_KEYS`."""
    _, _, a, pl, pr, xd, yd, ad, _, prd = state
    d = math.degrees
    return dict(zip(SECTION_KEYS, (math.hypot(xd, yd), d(math.atan2(-yd, xd)), d(pl), d(pr), d(prd), d(a), d(ad)),
                    strict=True))


def hip_work_series(states: JointStates) -> tuple[np.ndarray, np.ndarray]:
    """(stamps in ns, cumulative hip work in J) from consecutive joint_states messages."""
    hips = [wire.INDEX["left_hip"], wire.INDEX["right_hip"]]
    stamps = np.asarray(states.stamp, dtype=np.int64)
    q = states.position[:, hips]
    u = states.effort[:, hips]
    dq = np.diff(q, axis=0)
    dq = (dq + math.pi) % (2 * math.pi) - math.pi  # hip angles are wrapped
    work = np.concatenate([[0.0], np.cumsum(np.sum(u[1:] * dq, axis=1))])
    return stamps, work


def stride_table(strides: list[Any], states: JointStates, weight: float | None) -> list[StrideRecord]:
    """One row per stride event (``states``: the run's joint states in the biped's joint order);
    ``weight`` (N, m g) for the cost of transport (NaN without it).
    :class:`~slip_msgs_py.biped_wire.WireError` for stride events without the biped layout."""
    check_biped_layout(strides, STRIDE_TOPIC)
    stamps, work = hip_work_series(states)
    rows: list[StrideRecord] = []
    previous_work = 0.0
    for msg in strides:
        fields = wire.event_fields(msg)
        t = wire.stamp_ns(msg.header.stamp)
        # the stride ends inside the tick (t_{k-1}, t_k]; work up to the section = work at t_k minus
        # the rest of that tick, which the simulator's own value accounts for exactly
        k = int(np.searchsorted(stamps, t))
        w_end = float(work[min(k, len(work) - 1)])
        _, refs = wire.observation_from(msg)
        length = fields["stride_length"]
        rows.append(StrideRecord(
            int(fields["stride_index"]), t * 1e-9, section_of(wire.state_from(msg)), fields["stride_time"], length,
            fields["mean_speed"], w_end - previous_work, fields["hip_work"],
            (w_end - previous_work) / (weight * length) if weight else math.nan,
            math.degrees(refs.trunk_reference), math.degrees(refs.landing_angle), refs.desired_speed,
        ))
        previous_work = w_end
    return rows


def as_dicts(rows: list[StrideRecord]) -> list[dict[str, Any]]:
    """The rows as plain dicts (the ``strides`` of the JSON report)."""
    return [asdict(r) for r in rows]


#: The return-map coordinates a bag gives (SI): the 7 physical section entries, then the controller
#: state carried across strides (the landing angle set at the last liftoff, the desired speed after the
#: stride layer's update; constant ones are dropped by the fit).
MAP_NAMES = ("speed", "velocity_angle", "left_leg_angle", "right_leg_angle", "right_leg_rate", "trunk_angle",
             "trunk_rate", "landing_angle_reference", "desired_speed")
PERTURBED = {"perturbation_speed": 0, "perturbation_trunk_angle": 5, "perturbation_trunk_rate": 6}


@dataclass
class SectionSeries:
    """The section state of every stride, in the coordinates of :data:`MAP_NAMES`."""

    times: np.ndarray  # s, sim time of each section
    sections: np.ndarray  # (strides, len(MAP_NAMES)), SI
    perturbations: np.ndarray  # same shape: what was added at each section (0 if none)
    #: the stride index of each section (None: consecutive); a stride lost between two recorder
    #: segments leaves a gap, and no stride pair is formed across it
    stride_index: np.ndarray | None = None


def section_series(strides: list[Any], desired_speed_updates: dict[int, float]) -> SectionSeries:
    """The section state of every stride event, in the coordinates of :data:`MAP_NAMES`.

    ``desired_speed_updates`` (stamp ns -> m/s) are the stride layer's answers to each stride event:
    the desired speed in the next stride, which is the controller state the map carries."""
    check_biped_layout(strides, STRIDE_TOPIC)
    rows, perturbations, times, indices = [], [], [], []
    for msg in strides:
        _, refs = wire.observation_from(msg)
        stamp = wire.stamp_ns(msg.header.stamp)
        rows.append([*Biped.section_of(np.array(wire.state_from(msg))), refs.landing_angle,
                     desired_speed_updates.get(stamp, refs.desired_speed)])
        fields = wire.event_fields(msg)
        p = [0.0] * len(MAP_NAMES)
        for name, index in PERTURBED.items():
            p[index] = fields.get(name, 0.0)
        perturbations.append(p)
        times.append(stamp * 1e-9)
        indices.append(int(fields["stride_index"]))
    return SectionSeries(np.array(times), np.array(rows, dtype=float), np.array(perturbations, dtype=float),
                         np.array(indices))


@dataclass
class Stability:
    """What the stride sections of a run say about its stability."""

    steady: SteadyState | None
    return_map: EmpiricalReturnMap | None
    recoveries: list[Recovery]
    problems: list[str]  # why an estimate is missing
    center: np.ndarray | None = None  # the fixed point recoveries are measured from (MAP_NAMES, SI)

    def center_section(self) -> dict[str, float] | None:
        """``center`` in the units of :data:`SECTION_KEYS` (degrees) for tables and plots."""
        if self.center is None:
            return None
        v, delta, pl, pr, prd, a, ad = self.center[:7]
        d = math.degrees
        return dict(zip(SECTION_KEYS, (float(v), d(delta), d(pl), d(pr), d(prd), d(a), d(ad)), strict=True))


def stability(series: SectionSeries, bootstrap: int = 400) -> Stability:
    """Steady state, empirical return map (near the steady state when one was found) and recoveries."""
    problems: list[str] = []
    steady: SteadyState | None = None
    fit: EmpiricalReturnMap | None = None
    try:
        steady = steady_state(series.sections, MAP_NAMES, perturbations=series.perturbations)
    except EmpiricalError as exc:
        problems.append(f"steady state: {exc}")
    try:
        fit = fit_return_map(series.sections, MAP_NAMES, series.perturbations,
                             center=None if steady is None else steady.mean, bootstrap=bootstrap,
                             stride_index=series.stride_index)
    except EmpiricalError as exc:
        problems.append(f"return map: {exc}")
    if fit is not None and not fit.identifiable:
        problems.append(f"return map: max|eig| is not identifiable from these strides ({fit.not_identifiable}); "
                        "excite more directions (slip-bringup --perturb-count 8 --perturb-every 8, docs/bags.md) "
                        "and read the recovery strides, which do not depend on it")
    center = steady.mean if steady is not None else None
    if fit is not None:  # the fitted map's fixed point: better than a steady stretch between dense perturbations
        fitted = dict(zip(fit.names, fit.fixed_point, strict=True))
        center = np.array([fitted.get(n, m) for n, m in zip(MAP_NAMES, series.sections.mean(axis=0), strict=True)])
    found = (recoveries(series.sections, MAP_NAMES, list(series.times), series.perturbations, center)
             if center is not None else [])
    return Stability(steady, fit, found, problems, center)


def model_series(sim: Any, fixed_section: np.ndarray, series: SectionSeries) -> tuple[SectionSeries, str]:
    """The model's own sections under the bag's perturbations, in :data:`MAP_NAMES` coordinates.

    From the model's fixed point, the perturbation the bag recorded at section k is added at section k
    and the model's stride map (continuous control) gives section k+1, for as many sections as the bag
    has. Fed to :func:`stability`, it shows what the bag's *estimator* makes of the model itself with
    the same excitation, which separates a difference of plant (the 1 kHz hold, ROS) from a bias of the
    estimate. Returns the series (shorter if the model falls) and the fall reason ("" if none)."""
    names = tuple(sim.section_names)
    controller = sim.controller
    phi_index = names.index("landing_angle_deg") if "landing_angle_deg" in names else None
    integral_index = names.index("speed_integral_mps") if "speed_integral_mps" in names else None
    base = controller.references
    x = np.array(fixed_section, dtype=float)
    rows, times, t = [], [], 0.0
    reason = ""
    for k in range(len(series.sections)):
        for index in PERTURBED.values():
            x[index] += series.perturbations[k, index]
        landing = x[phi_index] if phi_index is not None else base.landing_angle
        desired = (controller.speed.commanded_speed + controller.speed.gain * x[integral_index]
                   if integral_index is not None else base.desired_speed)
        rows.append([*x[:7], landing, desired])
        times.append(t)
        if k == len(series.sections) - 1:
            break
        result = sim.stride(x)
        if result.fell:
            reason = result.fall_reason or "fell"
            break
        t += result.stride_time
        x = np.array(result.section, dtype=float)
    count = len(rows)
    return SectionSeries(np.array(times), np.array(rows, dtype=float), series.perturbations[:count].copy()), reason
