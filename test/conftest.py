"""Fixtures for the cross-package integration tests: nodes as separate processes over real DDS.

Every test gets its own ROS_DOMAIN_ID (held exclusively for the test's duration) and loopback-only
discovery; every process a test starts is stopped with SIGTERM (then SIGKILL) even when it fails.
"""
from __future__ import annotations

import os
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / 'tools'))
sys.path.insert(0, str(Path(__file__).resolve().parent))

import ros_domain  # noqa: E402
from procs import ProcessGroup  # noqa: E402


@pytest.fixture
def ros_env() -> Iterator[dict[str, str]]:
    """Environment for node processes: a private domain ID, discovery on loopback only."""
    reservation = ros_domain.reserve()
    env = dict(os.environ)
    env['ROS_DOMAIN_ID'] = str(reservation.domain_id)
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env['PYTHONUNBUFFERED'] = '1'
    try:
        yield env
    finally:
        reservation.release()


@pytest.fixture
def procs(ros_env: dict[str, str], tmp_path: Path) -> Iterator[ProcessGroup]:
    """Start processes with ``procs.start(...)``; all are stopped at the end of the test."""
    group = ProcessGroup(ros_env, tmp_path)
    try:
        yield group
    finally:
        group.stop_all()
