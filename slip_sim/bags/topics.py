"""The topics of a slip_biped run that the bag tools read, and the metadata keys of its configuration.

The wire schema with QoS is :mod:`slip_msgs_py.topics` (ROS); these are the names alone, for reading
bags without ROS.
"""

from __future__ import annotations

STATES_TOPIC = "/slip/joint_states"
STATE_TYPE = "sensor_msgs/msg/JointState"  # of the state and event topics
MARKERS_TOPIC = "/slip/markers"
TOUCHDOWN_TOPIC = "/slip/events/touchdown"
LIFTOFF_TOPIC = "/slip/events/liftoff"
STRIDE_TOPIC = "/slip/events/stride"
FALL_TOPIC = "/slip/events/fall"
EVENT_TOPICS = (TOUCHDOWN_TOPIC, LIFTOFF_TOPIC, STRIDE_TOPIC, FALL_TOPIC)
ACTIVE_LAYERS_TOPIC = "/slip/active_layers"
DIAGNOSTICS_TOPIC = "/diagnostics"
SWITCH_STATUS = "slip_biped/switch"  # the /diagnostics status of a layer switch
STRIDE_REFERENCES_TOPIC = "/slip/stride_layer/references"
#: ``custom_data`` keys of the bag metadata: the model YAML text, and the path it was read from
CONFIG_KEY = "slip_biped.config"
CONFIG_PATH_KEY = "slip_biped.config_path"
