"""Two separate processes exchange apf_msgs/Detections over real Fast DDS on loopback."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

SCRIPTS = Path(__file__).resolve().parent / 'scripts'


@pytest.mark.parametrize('listener_first', [False, True])
def test_detections_cross_process(procs, ros_env, listener_first) -> None:
    listener_cmd = [sys.executable, SCRIPTS / 'detections_listener.py', '5', '15']
    if listener_first:
        listener = procs.start(listener_cmd, 'listener')
        procs.start([sys.executable, SCRIPTS / 'detections_talker.py'], 'talker')
    else:
        procs.start([sys.executable, SCRIPTS / 'detections_talker.py'], 'talker')
        listener = procs.start(listener_cmd, 'listener')
    try:
        rc = listener.wait(timeout=20)
    except subprocess.TimeoutExpired:
        pytest.fail(f'listener hung\n{procs.dump()}')
    assert rc == 0, f'listener got no detections\n{procs.dump()}'
    lines = [json.loads(line) for line in procs.log(listener).splitlines() if line.startswith('{')]
    assert len(lines) == 5
    seqs = [m['objects'][0]['z'] for m in lines]
    assert seqs == sorted(seqs) and len(set(seqs)) == 5, seqs
    for m in lines:
        assert m['frame_id'] == 'base_link'
        target, obstacle = m['objects']
        assert (target['kind'], target['x'], target['y']) == (0, 2.5, -0.25)
        assert (obstacle['kind'], obstacle['x'], obstacle['y']) == (1, 1.25, 0.5)
        assert obstacle['radius'] == pytest.approx(0.1)
        assert target['confidence'] == pytest.approx(0.75)


def test_domains_are_isolated(procs, ros_env) -> None:
    """A listener on another domain ID hears nothing: each test run's graph is private."""
    import ros_domain

    other = ros_domain.reserve()
    try:
        procs.start([sys.executable, SCRIPTS / 'detections_talker.py'], 'talker')
        listener = procs.start([sys.executable, SCRIPTS / 'detections_listener.py', '1', '4'],
                               'listener', extra_env={'ROS_DOMAIN_ID': str(other.domain_id)})
        assert listener.wait(timeout=15) == 3, procs.dump()
    finally:
        other.release()
