"""The simulator node for the one-leg models (Trunk-SLIP, actuated-SLIP): ``slip-sim`` runs it when its
``config`` is a ``trunk-slip`` or ``actuated-slip`` YAML (:func:`slip_sim.nodes.simulator.simulator_class`
picks the node class by the registry's number of legs of the configuration's model).

Lockstep, as for the biped: every control tick k it publishes ``/slip/joint_states`` (stamp ``k T``)
and ``/clock``, waits for the active real-time layer's ``/slip/hip_torque_cmd`` stamped for that tick
(names ``hip``, ``landing_angle``; :mod:`slip_msgs_py.one_leg_wire`), and steps
:class:`slip_sim.runtime.one_leg_plant.OneLegPlant` one period holding it; every touchdown, liftoff,
stride (each touchdown is a Poincare section) and fall inside the period is published at its exact
time. There are no event-to-event or stride-to-stride layers for these models.

**Safe policy**: with no active real-time layer, or when its command does not come within
``watchdog_timeout`` (wall seconds, default 0.05), the command is zero hip torque with the leg placed at
the configured landing angle (Trunk-SLIP: the configured leg reset, beta_r or theta_r + alpha - 90 deg;
actuated-SLIP: ``landing_angle_deg``) — a passive spring leg; watchdog trips are reported on
``/diagnostics``, and each takeover and its end is a safety event on ``/slip/events/safety``, as the biped's.
Without hip torque the runner loses its trunk or its energy and falls; the fall
is published with its reason.

Units are the model's: ``control_period`` is in s for Trunk-SLIP and in dimensionless time
(sqrt(l0 / g)) for actuated-SLIP, and so are the stamps and ``/clock``.

Services, as for the biped: ``/slip/switch_controller`` (the ``real_time`` role only), ``/slip/pause``,
``/slip/reset`` (back to the configured section state), ``/slip/perturb`` (``d_speed`` in the model's
speed unit, ``d_trunk_angle_deg``, ``d_trunk_rate_deg_s``; Trunk-SLIP only for the trunk; ``d_ground``, a
step of the ground at the foot in the model's length unit; applied at
the next touchdown).
"""

from __future__ import annotations

from diagnostic_msgs.msg import DiagnosticStatus
from rcl_interfaces.msg import ParameterDescriptor
from sensor_msgs.msg import JointState
from visualization_msgs.msg import MarkerArray

from slip_control.runtime.safety import CAUSE_NO_LAYER, CAUSE_WATCHDOG, SafetyEvent, SafetySupervisor
from slip_msgs_py import one_leg_wire as wire
from slip_msgs_py import topics
from slip_msgs_py.markers import one_leg_markers
from slip_sim.closed_loop import registry
from slip_sim.closed_loop.registry import MODEL_SPECS, ONE_LEG_MODELS
from slip_sim.models.common import Vector
from slip_sim.nodes.sim_common import NODE_NAME as NODE_NAME  # the same node name for every model
from slip_sim.nodes.sim_common import SimulatorBase, stride_extras
from slip_sim.runtime.biped_plant import PlantEvent
from slip_sim.runtime.one_leg_plant import OneLegPlant


class OneLegSimulatorNode(SimulatorBase):
    """The Trunk-SLIP / actuated-SLIP plant behind ROS topics and services (lockstep with a real-time layer)."""

    TIME_UNIT = ""  # the model's unit (s for Trunk-SLIP, sqrt(l0 / g) for actuated-SLIP)
    COMMAND_FIELDS = ("hip_torque", "landing_angle")
    COMMAND_UNIT = "(model units: torque, rad)"

    def __init__(self, cli_args: list[str] | None = None) -> None:
        super().__init__(cli_args)
        self.declare_parameter("config", "", ParameterDescriptor(
            description="model YAML (config/trunk_slip_*.yaml, config/actuated_slip.yaml)"))
        self.declare_parameter("control_period", 1e-3, ParameterDescriptor(
            description="s (actuated-SLIP: dimensionless time)"))
        self.declare_parameter("watchdog_timeout", 0.05, ParameterDescriptor(description="wall s"))
        self.declare_parameter("marker_period", 0.02, ParameterDescriptor(
            description="/slip/markers every this long (the model's time unit); 0 = off"))
        self.declare_parameter("start_paused", True)
        self.declare_parameter("wait_for_recorder", False, ParameterDescriptor(
            description="before the first tick, wait until a recorder is matched on /clock, the state and events"))
        self.config = self._load_config("a model YAML, e.g. config/trunk_slip_case_d.yaml", ONE_LEG_MODELS,
                                        f"this simulator node runs {', '.join(ONE_LEG_MODELS)}")
        self.model = self.config.model
        self._read_common_parameters()
        self.sim = registry.build(self.config)
        self.initial_section = registry.to_internal(self.sim, self.config.guess)
        self.safe = registry.safe_law(self.model, self.config.physical, self.config.control)
        self.marker_every = max(0, round(float(self.get_parameter("marker_period").value) / self.period))
        self.hip_to_com = float(getattr(self.config.physical, "hip_to_com", 0.0))
        self.pub_markers = self.create_publisher(MarkerArray, topics.MARKERS.name, topics.RELIABLE)
        self.pub_safety = self.create_publisher(JointState, topics.SAFETY.name, topics.RELIABLE)
        self.safety: SafetySupervisor[tuple[float, float]] = SafetySupervisor(self.safe.command, self._publish_safety)
        self._create_switcher(self.model)
        self._create_common_interfaces()
        self._reset_plant()
        assert self.switch_host is not None  # (made by _create_switcher)
        self.switch_host.publish_active_layers()

    # ---------------------------------------------------------------------------------- state
    def _start_plant(self) -> None:
        self.plant = OneLegPlant(self.sim, self.initial_section, self.period, terrain=self.config.terrain)
        self.last_torques = self.plant.last_command

    # ------------------------------------------------------------------------------ callbacks
    def _decode_command(self, msg: JointState) -> tuple[int, float, float]:
        return wire.command_from(msg)  # (stamp, tau, beta)

    # ------------------------------------------------------------------------------- the loop
    def _message(self, stamp: int, state: Vector, in_stance: bool, out: JointState | None = None) -> JointState:
        obs = self.plant.observe(state, in_stance)
        legs = self.plant.leg_readings(state, in_stance)
        return wire.state_message(stamp, self.model, state, obs, legs, self.plant.last_command[0], out)

    def _publish_state(self, stamp: int) -> None:
        self.state_msg = self._message(stamp, self.plant.state, self.plant.in_stance, self.state_msg)
        self.pub_state.publish(self.state_msg)  # first: the real-time layer computes while we publish the clock
        self.clock_msg.clock = self.state_msg.header.stamp
        self.pub_clock.publish(self.clock_msg)
        if self.marker_every and self.plant.tick % self.marker_every == 0:
            p = self.state_msg.position
            trunk = MODEL_SPECS[self.model].has_trunk
            names = list(self.state_msg.name)
            self.pub_markers.publish(one_leg_markers(
                (p[0], p[1]), p[names.index("trunk_pitch")] if trunk else None, p[names.index("leg_angle")],
                p[names.index("leg_length")], p[names.index("contact")] > 0.5, self.state_msg.header.stamp,
                self.hip_to_com, terrain=self.plant.terrain))

    def _command_for(self, stamp: int) -> tuple[float, float]:
        observation = self.plant.observation()  # what the tick's state message says
        if not self.switcher.active["real_time"]:
            return self.safety.safe(stamp, observation, CAUSE_NO_LAYER)
        command = self._await_command(stamp)
        if command is not None:
            return self.safety.commanded(stamp, command)
        self._diagnostic(DiagnosticStatus.ERROR, "watchdog: no command from the real-time layer; safe policy",
                         trips=self.watchdog.trips, tick=self.plant.tick)
        return self.safety.safe(stamp, observation, CAUSE_WATCHDOG)

    def _publish_safety(self, event: SafetyEvent) -> None:
        """The safe policy took over or ended: the state then, ``safe_policy``, ``watchdog_trips``, ``cause``."""
        base = self._message(event.stamp, self.plant.state, self.plant.in_stance)
        extras = {"safe_policy": float(event.entered), "watchdog_trips": float(self.watchdog.trips),
                  "cause": event.cause}
        self.pub_safety.publish(wire.event_message(base, self.plant.stride_index, extras))
        self.get_logger().warning(f"t={event.stamp * 1e-9:.3f}: safe policy {'on' if event.entered else 'off'}")

    def _handle_event(self, event: PlantEvent) -> None:
        in_stance = event.kind in ("touchdown", "stride") or (event.kind == "fall" and self.plant.in_stance)
        base = self._message(wire.seconds_to_ns(event.time), event.state, in_stance)
        extras = stride_extras(event) if event.kind == "stride" else {}
        self.pub_events[event.kind].publish(wire.event_message(base, event.stride_index, extras))
        if event.kind == "fall":
            self._report_fall(event)
