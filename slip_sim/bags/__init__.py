"""Recorded runs (rosbag2 bags) without ROS: the analysis layer of the bag tools.

- :mod:`~slip_sim.bags.reader`: open a bag and read what the tools need (:func:`open_bag`, :func:`bag_info`,
  :func:`read_run`, :func:`stored_config`, :func:`stored_model`);
- :mod:`~slip_sim.bags.analysis`: the per-stride table and the stability estimates from the messages;
- :mod:`~slip_sim.bags.report`: what ``slip-bag analyze`` reports (:func:`~slip_sim.bags.report.analyze_bag`);
- :mod:`~slip_sim.bags.series`: a run as time series and event times for the figures;
- :mod:`~slip_sim.bags.decode`: bulk decoding of ``sensor_msgs/JointState`` bytes at fixed offsets;
- :mod:`~slip_sim.bags.writer` and :mod:`~slip_sim.bags.repair`: writing bags (the recorder) and
  recovering those of a killed recorder;
- :mod:`~slip_sim.bags.errors`: the errors. The topic names and types are the wire schema's one table,
  :mod:`slip_msgs_py.topics`, which imports without rclpy.

Functions here return results and raise :class:`BagError` (one line saying why); they never print.
Long reads take a ``progress`` object (anything with ``update``, e.g. :class:`slip_sim.progress.Progress`).
"""

from __future__ import annotations

from slip_sim.bags.errors import BagError, RecordingError, RepairError
from slip_sim.bags.reader import bag_info, open_bag, read_run, stored_config, stored_model

__all__ = ["BagError", "RecordingError", "RepairError", "bag_info", "open_bag", "read_run", "stored_config",
           "stored_model"]
