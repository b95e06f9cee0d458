"""The simulated robot reaches the target in the paper's scenes (launched: sim.launch.yaml).

Separate processes over DDS: fake camera → detector → planner → driver → mock MCU (pty), judged by
mission_monitor from ground truth (world = start ∘ odom) against the world file.
"""
from __future__ import annotations

from pathlib import Path

import pytest
from sim_stack import SimStack

# Simulated missions take 12-20 s (1.9-2.3 m at <= 0.25 m/s); the bound leaves room for a loaded
# machine without letting a wandering robot pass.
TIME_BOUND_S = 45.0


@pytest.mark.parametrize('world', ['fig4', 'fig9', 'fig10', 'cluttered'])
def test_robust_reaches_the_target(procs, tmp_path: Path, world: str) -> None:
    stack = SimStack.launch(procs, tmp_path, world, 'robust')
    s = stack.wait_mission(TIME_BOUND_S)
    print(f'{world}: {s}')
    assert s['outcome'] == 'REACHED', f'{s}\n{procs.dump()}'
    assert s['success'] and s['min_clearance_m'] > 0.0, s
    assert s['time_s'] < TIME_BOUND_S, s
    # Stopped at the target: the planner arrives with its circle 0.05 m from the 0.10 m cylinder
    # (centre 0.39 m away); the camera's range error adds a few centimetres.
    assert s['final_distance_m'] < 0.6, s
    assert s['method'] == 'robust'


def test_namespaced_robot_reaches_the_target(procs, tmp_path: Path) -> None:
    """namespace:=robot1: every topic under /robot1, the mission still works."""
    stack = SimStack.launch(procs, tmp_path, 'fig4', 'robust', namespace='robot1')
    s = stack.wait_mission(TIME_BOUND_S)
    assert s['outcome'] == 'REACHED' and s['success'], f'{s}\n{procs.dump()}'


def test_robot_in_one_process_reaches_the_target(procs, tmp_path: Path) -> None:
    """container:=true: detector, planner and driver in one robot_container process, one executor.

    Same launch file, topics and parameters: the mission is judged exactly as the separate-process
    one, and the launch really started three processes (mock MCU, fake camera, the container).
    """
    stack = SimStack.launch(procs, tmp_path, 'fig10', 'robust', container=True)
    assert set(stack.pids) == {'mock_mcu', 'fake_camera_node', 'robot_container'}, stack.pids
    s = stack.wait_mission(TIME_BOUND_S)
    assert s['outcome'] == 'REACHED' and s['success'], f'{s}\n{procs.dump()}'
    assert s['min_clearance_m'] > 0.0 and s['final_distance_m'] < 0.6, s
    assert s['method'] == 'robust'   # the per-node --param reached the planner in the container
