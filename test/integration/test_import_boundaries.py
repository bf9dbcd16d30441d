"""What imports without what, checked in a fresh interpreter."""

from __future__ import annotations

import subprocess
import sys

from support import ROOT


def test_the_one_topic_table_imports_without_rclpy_and_the_bag_tools_use_it() -> None:
    """slip_msgs_py.topics is the table the nodes and the bag tools share: it imports without rclpy (its
    QoS profiles load rclpy on first use), and the bag tools' per-tick topics are its names."""
    from slip_msgs_py import topics
    from slip_sim.bags.repair import TICK_TOPICS
    from slip_sim.bags.writer import RUN_CONFIG_TOPIC

    probe = "import sys, slip_msgs_py.topics as t; print(t.JOINT_STATES.name, 'rclpy' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True, cwd=ROOT)
    assert out.stdout.split() == ["/slip/joint_states", "False"]
    assert RUN_CONFIG_TOPIC == topics.RUN_CONFIG.name
    assert topics.RELIABLE.depth == 10_000  # the QoS profiles, through the table
    per_tick = {topics.CLOCK, topics.JOINT_STATES, topics.HW_JOINT_STATES, topics.IMU, *topics.FOOT_WRENCHES,
                topics.TRUTH_JOINT_STATES}
    assert set(TICK_TOPICS) == {t.name for t in per_tick}
