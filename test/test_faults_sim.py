"""Faults of the launched simulated robot: dead nodes, a dead camera, a noisy serial line.

Times are measured on the wall clock: the test takes it just before the signal, the mock MCU
stamps every SET_RATES frame it receives (``--log-frames``) and its watchdog trip.
"""
from __future__ import annotations

import signal
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
import rclpy
from apf_base_driver.protocol import BAUD
from rclpy.executors import SingleThreadedExecutor
from sim_stack import SimStack, wheels_at_rest

from apf_msgs.msg import PlannerStatus


def launch_and_drive(procs, tmp_path: Path, **kw: object) -> SimStack:
    stack = SimStack.launch(procs, tmp_path, 'fig4', 'robust', **kw)  # type: ignore[arg-type]
    procs.wait_for(stack.moving, 30.0, 'the robot to drive (wheels > 200 steps/s)')
    return stack


@pytest.fixture
def status_probe(ros_env: dict[str, str]) -> Iterator[list[tuple[float, int, str]]]:
    """(wall time, state, detail) of every /apf/status message, from a node in this process."""
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=int(ros_env['ROS_DOMAIN_ID']))
    node = rclpy.create_node('status_probe', context=ctx)
    seen: list[tuple[float, int, str]] = []
    node.create_subscription(PlannerStatus, 'apf/status',
                             lambda m: seen.append((time.time(), int(m.state), m.detail)), 10)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    thread = threading.Thread(target=ex.spin, daemon=True)
    thread.start()
    try:
        yield seen
    finally:
        # Stop the spinning thread *before* destroying the node it waits on: destroying a node
        # under a running wait set is a use-after-free that crashed a later test in this process.
        ex.shutdown()
        thread.join(5.0)
        assert not thread.is_alive(), 'the status probe executor did not stop'
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)


def test_planner_killed_driver_stops_motors_within_half_a_second(procs, tmp_path: Path) -> None:
    stack = launch_and_drive(procs, tmp_path)
    t_kill = stack.kill('planner_node', signal.SIGKILL)   # no goodbye zero command
    procs.wait_for(lambda: stack.first_zero_set_rates_after(t_kill) is not None, 3.0,
                   'a zero SET_RATES after the planner died')
    t_zero = stack.first_zero_set_rates_after(t_kill)
    assert t_zero is not None
    print(f'planner SIGKILL -> zero SET_RATES at the MCU: {t_zero - t_kill:.3f} s')
    assert t_zero - t_kill <= 0.5, f'driver stopped the motors {t_zero - t_kill:.3f} s after'
    # And the wheels come to rest (ramp at max_step_accel), the driver still alive.
    procs.wait_for(lambda: wheels_at_rest(stack.mcu_states()[-1]), 3.0, 'wheels at rest')
    assert stack.runner.poll() is None


@pytest.mark.parametrize('sig', [signal.SIGKILL, signal.SIGTERM])
def test_driver_killed_mcu_stops_within_0_3_s(procs, tmp_path: Path, sig: int) -> None:
    stack = launch_and_drive(procs, tmp_path)
    t_kill = stack.kill('driver_node', sig)

    def stopped_at() -> float | None:
        for st in stack.mcu_states():
            if st['t'] < t_kill:
                continue
            if st['watchdog_tripped_at'] is not None and st['watchdog_tripped_at'] > t_kill:
                return float(st['watchdog_tripped_at'])          # SIGKILL: the watchdog
            if st['estop'] or all(r == 0 for r in st['target']):
                # SIGTERM: the driver's goodbye (zero, then ESTOP); its frame time is exact.
                t = stack.first_zero_set_rates_after(t_kill)
                return t if t is not None else float(st['t'])
        return None

    procs.wait_for(lambda: stopped_at() is not None, 3.0, 'the mock MCU to stop the motors')
    t_stop = stopped_at()
    assert t_stop is not None
    print(f'driver {signal.Signals(sig).name} -> MCU stops: {t_stop - t_kill:.3f} s')
    # The watchdog runs 0.3 s from the last frame the MCU *received*; a SET_RATES the driver wrote
    # just before dying is still on the wire for up to its 22 bytes (0.44 ms at 500000 baud).
    in_flight_s = 22 * 10 / BAUD
    assert t_stop - t_kill <= 0.3 + in_flight_s, f'mock MCU stopped {t_stop - t_kill:.3f} s after'
    procs.wait_for(lambda: wheels_at_rest(stack.mcu_states()[-1]), 3.0, 'wheels at rest')


def test_camera_dead_planner_stops_the_robot(procs, tmp_path: Path,
                                             status_probe: list[tuple[float, int, str]]) -> None:
    stack = launch_and_drive(procs, tmp_path)
    procs.wait_for(lambda: any(s == PlannerStatus.MOVING for _, s, _ in status_probe), 10.0,
                   'MOVING on /apf/status')
    t_kill = stack.kill('fake_camera_node', signal.SIGKILL)
    stop_states = (PlannerStatus.STOPPED, PlannerStatus.TARGET_LOST)
    procs.wait_for(lambda: any(t > t_kill and s in stop_states for t, s, _ in status_probe), 3.0,
                   'STOPPED or TARGET_LOST after the camera died')
    t_state, state, detail = next((t, s, d) for t, s, d in status_probe
                                  if t > t_kill and s in stop_states)
    print(f'camera SIGKILL -> planner state {state} ({detail}): {t_state - t_kill:.3f} s')
    assert t_state - t_kill < 1.5, (state, detail)
    assert 'stale' in detail or state == PlannerStatus.TARGET_LOST, detail
    procs.wait_for(lambda: stack.first_zero_set_rates_after(t_kill) is not None, 3.0,
                   'a zero command on the serial line')
    procs.wait_for(lambda: wheels_at_rest(stack.mcu_states()[-1]), 3.0, 'wheels at rest')
    # Nothing moves again while the camera is dead, and planner and driver stay up.
    time.sleep(0.5)
    assert wheels_at_rest(stack.mcu_states()[-1])
    assert stack.runner.poll() is None


def test_one_percent_byte_corruption_still_reaches_the_target(procs, tmp_path: Path) -> None:
    stack = SimStack.launch(procs, tmp_path, 'fig4', 'robust', corrupt_rate=0.01)
    s = stack.wait_mission(45.0)
    assert s['outcome'] == 'REACHED' and s['success'], f'{s}\n{procs.dump()}'
    states = stack.mcu_states()
    assert states[-1]['crc_errors'] > 0, 'the corruption did not happen'
