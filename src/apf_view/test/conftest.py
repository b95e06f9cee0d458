"""Test session set-up: this test process gets a ROS domain ID no other test run uses."""
from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[3] / 'tools'))

import ros_domain

ros_domain.reserve_for_process()
