"""Every topic and service of the slip_biped runtime: name, type and QoS, in one place (the bag tools read
the names and types here too: this module imports without rclpy, its QoS profiles come with it on first use).

Only common_interfaces types are used on the wire, so bags open in off-the-shelf tools. See the
topic table of docs/runtime.md for each field's meaning and unit.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

#: the QoS profiles (:mod:`slip_msgs_py.qos`), reachable here as ``topics.RELIABLE`` etc. but imported (with
#: rclpy) only when first used: the table itself imports without rclpy (the bag tools read it)
QOS_PROFILES = ("RELIABLE", "NEWEST_ONLY", "LATCHED", "LATCHED_HISTORY", "CLOCK_QOS")


def __getattr__(name: str) -> Any:
    if name in QOS_PROFILES:
        from slip_msgs_py import qos

        return getattr(qos, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


@dataclass(frozen=True)
class Topic:
    name: str
    type_name: str  # ROS 2 type, e.g. "sensor_msgs/msg/JointState"
    description: str
    #: published TRANSIENT_LOCAL: recorded and replayed with LATCHED_HISTORY, so late joiners get the samples
    latched: bool = False


CLOCK = Topic("/clock", "rosgraph_msgs/msg/Clock", "simulation time, published every control tick")
JOINT_STATES = Topic(
    "/slip/joint_states", "sensor_msgs/msg/JointState",
    "the robot state every tick: joints, floating base, contacts and the references in effect",
)
ODOM = Topic("/slip/odom", "nav_msgs/msg/Odometry", "hip pose and velocity in the world frame, every tick")
HIP_TORQUE_CMD = Topic(
    "/slip/hip_torque_cmd", "sensor_msgs/msg/JointState",
    "hip torques (effort of left_hip, right_hip) from the active real-time layer, stamped with the state",
)
TOUCHDOWN = Topic("/slip/events/touchdown", "sensor_msgs/msg/JointState", "a touchdown: post-impact state")
LIFTOFF = Topic("/slip/events/liftoff", "sensor_msgs/msg/JointState", "a liftoff: state at liftoff")
STRIDE = Topic("/slip/events/stride", "sensor_msgs/msg/JointState", "a completed stride at the Poincare section")
FALL = Topic("/slip/events/fall", "sensor_msgs/msg/JointState", "a fall: state when it was detected")
SAFETY = Topic(
    "/slip/events/safety", "sensor_msgs/msg/JointState",
    "the safe policy took over (safe_policy 1) or ended (0): state layout + safe_policy, watchdog_trips, cause",
)
EVENT_LAYER_REFERENCES = Topic(
    "/slip/event_layer/references", "sensor_msgs/msg/JointState",
    "trunk_reference / landing_angle_reference updates from the event-to-event layer, stamped with the event",
)
STRIDE_LAYER_REFERENCES = Topic(
    "/slip/stride_layer/references", "sensor_msgs/msg/JointState",
    "desired_speed updates from the stride-to-stride layer, stamped with the stride event",
)
ACTIVE_LAYERS = Topic(
    "/slip/active_layers", "diagnostic_msgs/msg/DiagnosticStatus",
    "latched: the active layer of each role (values: real_time, event, stride -> node name or ''; "
    "tick, time, stride: where the last switch landed)", latched=True,
)
CONTROLLERS = Topic(
    "/slip/controllers", "diagnostic_msgs/msg/DiagnosticArray",
    "latched: every layer node the simulator knows, one status each (name = node; values role, state, "
    "active, model); republished when a node appears, changes state, is switched or disappears", latched=True,
)
COMMAND_AGE = Topic(
    "/slip/command_age", "std_msgs/msg/Float64",
    "real-time mode only: age (sim s) of the hip-torque command in use, -1 if none, every tick",
)
MARKERS = Topic("/slip/markers", "visualization_msgs/msg/MarkerArray", "stick figure, every marker_period")
DIAGNOSTICS = Topic("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray",
                    "watchdog, rejected commands, falls, and each layer switch with its command jump "
                    "(slip_biped/switch)")

STABILITY = Topic("/slip/stability", "diagnostic_msgs/msg/DiagnosticArray",
                  "slip-stability-monitor, after every stride: the bag analysis so far (status slip_biped/stability)")
#: the run's configuration (std_msgs/String: a comment line with its path, then the YAML): written into every
#: bag by the recorder, so a replayed bag publishes it
RUN_CONFIG = Topic("/slip/run_config", "std_msgs/msg/String", "the run's configuration (from a replayed bag)")
#: ``custom_data`` keys of a bag's metadata: the run's configuration YAML text, and the path it was read from
CONFIG_KEY = "slip_biped.config"
CONFIG_PATH_KEY = "slip_biped.config_path"

#: the name of the /diagnostics status that reports a layer switch and its command jump
SWITCH_STATUS = "slip_biped/switch"

#: Recorded beside ALL_TOPICS (every node publishes it): parameter changes.
PARAMETER_EVENTS = Topic("/parameter_events", "rcl_interfaces/msg/ParameterEvent", "parameter changes")

#: Not recorded: each layer node's own announcement (one latched sample per node: name = node, values role,
#: state, model); the simulator's controller manager reads them and publishes CONTROLLERS.
LAYER_ANNOUNCEMENTS = Topic(
    "/slip/layer_announcements", "diagnostic_msgs/msg/DiagnosticStatus",
    "latched, one publisher per layer node: its name, role, lifecycle state and model", latched=True,
)

#: Not recorded: the recorder's own report of how many publishers each of its subscriptions has matched.
RECORDER_STATUS = Topic(
    "/slip/recorder/matched", "diagnostic_msgs/msg/DiagnosticStatus",
    "latched: values topic -> number of publishers the recorder's subscription has matched",
)

ALL_TOPICS = (
    CLOCK, JOINT_STATES, ODOM, HIP_TORQUE_CMD, TOUCHDOWN, LIFTOFF, STRIDE, FALL, SAFETY,
    EVENT_LAYER_REFERENCES, STRIDE_LAYER_REFERENCES, ACTIVE_LAYERS, CONTROLLERS, COMMAND_AGE, MARKERS, DIAGNOSTICS,
    STABILITY,
)
EVENT_TOPICS = {"touchdown": TOUCHDOWN, "liftoff": LIFTOFF, "stride": STRIDE, "fall": FALL}
EVENT_TOPIC_NAMES = tuple(topic.name for topic in EVENT_TOPICS.values())

# ---------------------------------------------------------------- interface: hardware (biped)
# What a ros2_control robot offers (slip_msgs_py.hardware_wire), and the truth beside it for evaluation.
HW_JOINT_STATES = Topic("/joint_states", "sensor_msgs/msg/JointState",
                        "hardware: hip encoders (angle, rate, applied torque) and leg length sensors")
IMU = Topic("/imu/data", "sensor_msgs/msg/Imu", "hardware: trunk IMU (frame imu_link, REP-103)")
FOOT_WRENCHES = (
    Topic("/left_foot/wrench", "geometry_msgs/msg/WrenchStamped", "hardware: left foot force along the leg"),
    Topic("/right_foot/wrench", "geometry_msgs/msg/WrenchStamped", "hardware: right foot force along the leg"),
)
EFFORT_COMMANDS = Topic("/effort_controller/commands", "std_msgs/msg/Float64MultiArray",
                        "hardware: hip torques [left_hip, right_hip] (N m) from the real-time layer")
TRUTH_NAMESPACE = "/slip/truth"
TRUTH_JOINT_STATES = Topic(TRUTH_NAMESPACE + "/joint_states", "sensor_msgs/msg/JointState",
                           "hardware: the simulator's true state (layout of /slip/joint_states), for evaluation only")
TRUTH_EVENT_TOPICS = {
    kind: Topic(TRUTH_NAMESPACE + topic.name.removeprefix("/slip"), topic.type_name,
                f"hardware: the simulator's exact {kind} events, for evaluation only")
    for kind, topic in EVENT_TOPICS.items()
}
TRUTH_ODOM = Topic(TRUTH_NAMESPACE + "/odom", "nav_msgs/msg/Odometry", "hardware: the true hip pose and velocity")
SENSOR_TOPICS = (HW_JOINT_STATES, IMU, *FOOT_WRENCHES)
HARDWARE_TOPICS = (*SENSOR_TOPICS, EFFORT_COMMANDS, TRUTH_JOINT_STATES, *TRUTH_EVENT_TOPICS.values(), TRUTH_ODOM)


# services (all on the simulator node)
SWITCH_CONTROLLER = "/slip/switch_controller"  # rcl_interfaces/srv/SetParameters (see switch.py)
RESET = "/slip/reset"  # std_srvs/srv/Trigger
PAUSE = "/slip/pause"  # std_srvs/srv/SetBool (true = pause, false = resume)
PERTURB = "/slip/perturb"  # rcl_interfaces/srv/SetParameters: d_speed, d_trunk_angle_deg, d_trunk_rate_deg_s
