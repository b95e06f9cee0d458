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


def test_sun_is_trapped_on_the_axis_and_robust_is_not(procs, tmp_path: Path) -> None:
    """Axis-aligned collinear scene: Sun's (1+α, 1+β) scaling cannot turn a repulsion along X."""
    # The paper's claim is about the force model: without the arena walls (a sideways repulsion)
    # and the look-around before moving (it turns the robot off the axis), which break the axis
    # symmetry the trap needs.
    params = tmp_path / 'paper_only.yaml'
    params.write_text((Path(__file__).resolve().parents[1] / 'src/apf_bringup/config/sim.yaml')
                      .read_text().replace(
                          '    camera_x_m: 0.16', '    camera_x_m: 0.16\n'
                          '    look_before_move: false\n    search_enabled: false', 1))
    sun = SimStack.launch(procs, tmp_path / 'sun', 'collinear_axis', 'sun',
                          extra_args=['boundary_world:=', f'params_file:={params}'])
    s = sun.wait_mission(TIME_BOUND_S)
    assert s['outcome'] == 'TRAPPED', f'{s}\n{procs.dump()}'
    assert s['min_clearance_m'] > 0.0, s        # trapped in front of the obstacle, not on it
    # Short of the target: it stands at the obstacle (0.377 m before the target, contact at
    # 0.2 m from its centre), on the axis or oscillating beside it; arrival would be 0.39 m.
    assert s['final_distance_m'] > 0.5, s
    procs.stop_all()

    robust = SimStack.launch(procs, tmp_path / 'robust', 'collinear_axis', 'robust')
    r = robust.wait_mission(TIME_BOUND_S)
    assert r['outcome'] == 'REACHED' and r['success'], f'{r}\n{procs.dump()}'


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
