"""The control runtime, free of ROS: what a controller manager does between a plant and the layers, in the
manner of ros2_control. :mod:`.switching` (which layer is active in each role, ``switch_controller``'s
rules), :mod:`.references` (the one holder of the references the upper layers update), :mod:`.safety` (the
watchdog, the safe policies and the safety events), :mod:`.falls` (a fall judged from the estimate),
:mod:`.lockstep` (the wait for a tick's answer with an
injectable clock) and :mod:`.hardware` (the interface a plant offers: read, write, step). The ROS nodes
and the offline runs use these same objects."""
