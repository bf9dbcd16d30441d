"""The slip_biped wire schema, in Python: it defines no ROS message types (custom messages are hard to build
with the PyPI wheels), only how the system uses common_interfaces' ones: topic names, types and QoS
(:mod:`.topics`), the biped's and the one-leg models' encoders and decoders of states, commands, events and
references (:mod:`.biped_wire`, :mod:`.one_leg_wire`), the ros2_control hardware topics
(:mod:`.hardware_wire`), the structured status messages (:mod:`.status_wire`), markers and discovery."""
