"""The pure APF core: force models (forces.py), motion, navigator, simulator; no ROS imports."""
