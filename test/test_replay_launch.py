"""replay.launch.yaml through the runner: the committed sample bag drives a fresh detector and
planner on the bag's clock, and the planner drives the recorded run to the target again."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SAMPLE = REPO / 'src' / 'apf_bag' / 'test' / 'data' / 'sample_run'
SCRIPTS = Path(__file__).resolve().parent / 'scripts'
STOPPED, MOVING, REACHED = 5, 1, 2


def test_replay_launch_reaches_the_target_on_bag_time(procs) -> None:
    probe = procs.start([sys.executable, SCRIPTS / 'status_probe.py', '60'], 'probe')
    runner = procs.start([sys.executable, '-m', 'apf_bringup.launch', 'replay',
                          f'bag:={SAMPLE}', '--sigterm-timeout', '3'], 'launch')
    try:
        rc = probe.wait(timeout=75)
    except subprocess.TimeoutExpired:
        pytest.fail(f'status probe hung\n{procs.dump()}')
    assert rc == 0, f'the replayed planner never reported REACHED\n{procs.dump()}'
    summary = json.loads(procs.log(probe).splitlines()[-1])
    states = summary['states']
    assert states[-1] == REACHED and MOVING in states, states
    assert set(states) <= {STOPPED, MOVING, REACHED}, f'unexpected states {states}'
    assert summary['commands'] > 50, 'the planner published (almost) no /replay/cmd_vel'
    assert runner.poll() is None, 'a replay process died\n' + procs.dump()
    assert procs.terminate(runner) == 0, procs.dump()
    assert 'all processes stopped; exit status 0' in procs.log(runner)
