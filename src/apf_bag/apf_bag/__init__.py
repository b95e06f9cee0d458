"""Record, play and inspect rosbag2 bags (sqlite3, MCAP) with the pure-Python ``rosbags`` library.

``python -m apf_bag record|play|info``: see ``docs/bag.md``. The timing, selection and
splitting logic lives in :mod:`apf_bag.core` (no ROS imports); ``record`` and ``play``
are the thin rclpy layers.
"""
