"""Record, play and inspect rosbag2 bags (MCAP and sqlite3) of every distro from Foxy to Jazzy.

``python -m apf_bag record|play|info``: see ``src/apf_bag/README.md``. Reading: :mod:`.reader`
(over :mod:`.metadata`, :mod:`.mcap_storage`, :mod:`.sqlite_storage`); the timing, selection and
splitting logic lives in :mod:`apf_bag.core` (no ROS imports); ``record`` and ``play`` are the thin
rclpy layers; writing uses the ``rosbags`` writer (:mod:`.writer`).
"""
