"""robot_container's own arguments and the container entries of the shipped launch files."""
from __future__ import annotations

from pathlib import Path

import pytest
from apf_bringup.errors import LaunchFileError
from apf_bringup.launch_file import read_launch_file
from apf_bringup.robot_container import (
    UsageError,
    params_file,
    parse_node_params,
    split_ros_args,
)
from apf_bringup.substitutions import Context, ament_package_prefix

from apf_common import yamlio


def test_node_params_are_per_node_and_yaml_typed(tmp_path: Path) -> None:
    got = parse_node_params(['planner_node:method:=sun', 'planner_node:rate_hz:=1e1',
                             'driver_node:port:=/dev/ttyACM0', 'driver_node:autostart:=true',
                             'driver_node:token:='])
    assert got == {'planner_node': {'method': 'sun', 'rate_hz': 10.0},
                   'driver_node': {'port': '/dev/ttyACM0', 'autostart': True, 'token': ''}}
    doc = yamlio.load(params_file(got, tmp_path))
    # /**/NODE: matches the node under any namespace (a bare NODE key does not).
    assert doc == {'/**/planner_node': {'ros__parameters': got['planner_node']},
                   '/**/driver_node': {'ros__parameters': got['driver_node']}}


@pytest.mark.parametrize('word', ['method:=sun', 'planner_node:method', ':method:=x',
                                  'planner_node::=x', 'planner_node:m:=[1, 2'])
def test_bad_node_param_says_the_form(word: str) -> None:
    with pytest.raises(UsageError, match=r'NODE:NAME:=VALUE|not valid YAML'):
        parse_node_params([word])


def test_split_ros_args() -> None:
    assert split_ros_args(['--nodes', 'planner', '--ros-args', '-r', '__ns:=/r1']) == (
        ['--nodes', 'planner'], ['--ros-args', '-r', '__ns:=/r1'])
    assert split_ros_args(['--nodes', 'planner']) == (['--nodes', 'planner'], [])


def _installed() -> None:
    try:
        ament_package_prefix('apf_bringup')
    except LaunchFileError:
        pytest.skip('apf_bringup is not built into the ament index')


@pytest.mark.parametrize(('camera', 'nodes'), [('true', 'detector,planner,driver'),
                                               ('false', 'planner,driver')])
def test_sim_container_has_the_same_parameters(camera: str, nodes: str) -> None:
    _installed()
    sim = Path(__file__).resolve().parents[1] / 'launch' / 'sim.launch.yaml'
    args = {'namespace': 'robot1', 'method': 'sun', 'camera': camera}
    one = read_launch_file(sim, {**args, 'container': 'true'}, Context())
    sep = read_launch_file(sim, args, Context())
    (container,) = [p for p in one.processes if p.name == 'robot_container']
    cmd = list(container.cmd)
    assert cmd[cmd.index('--nodes') + 1] == nodes
    assert 'planner_node:method:=sun' in cmd and '__ns:=/robot1' in cmd
    assert '-r' in cmd and 'driver_node:odom:=odom' in cmd
    assert '__node:=' not in ' '.join(cmd), 'renaming would rename every node in the process'
    # Every params file a separate node gets, the container gets too.
    files = {c[i + 1] for p in sep.processes if p.name in ('detector_node', 'planner_node',
                                                           'driver_node')
             for c in [p.cmd] for i, w in enumerate(c) if w == '--params-file'}
    assert files == {cmd[i + 1] for i, w in enumerate(cmd) if w == '--params-file'}
    assert [p.name for p in one.processes if p.name != 'robot_container'] == (
        ['mock_mcu', 'fake_camera_node'] if camera == 'true' else ['mock_mcu'])


def test_robot_container_launch() -> None:
    _installed()
    robot = Path(__file__).resolve().parents[1] / 'launch' / 'robot.launch.yaml'
    plan = read_launch_file(robot, {'container': 'true', 'port': '/dev/ttyX'}, Context())
    assert [p.name for p in plan.processes] == ['camera_node', 'robot_container']
    assert 'driver_node:port:=/dev/ttyX' in plan.processes[1].cmd
