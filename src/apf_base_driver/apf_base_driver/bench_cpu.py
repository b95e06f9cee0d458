"""``python -m apf_base_driver.bench_cpu``: CPU of ``driver_node`` during a simulated drive.

Starts ``mock_mcu`` on a pty (UART modelled at 115200 baud) and ``driver_node`` on it as separate
processes, publishes ``cmd_vel`` from this process the way the planner does (``--cmd-hz``, a
command that changes every message: a gentle curve) and subscribes to ``odom`` as it does, waits
until the link is up and the wheels turn, then reads the driver's utime + stime from
``/proc/<pid>/stat`` over ``--window-s`` windows. Prints a markdown table: CPU of one core [%]
per window. ``APF_BENCH_CPROFILE=FILE`` runs the driver under cProfile (slower) into FILE.
"""
from __future__ import annotations

import math
import os
import sys
import tempfile
import time
from pathlib import Path

import rclpy
from apf_common.processes import ProcessGroup
from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry
from rclpy.executors import SingleThreadedExecutor

from apf_common import cli
from apf_msgs.msg import StepperState

CLK_TCK = os.sysconf('SC_CLK_TCK')


def cpu_s(pid: int) -> float:
    """CPU time (utime + stime) of process ``pid`` [s], all its threads."""
    fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / CLK_TCK


def _wait(cond: object, ex: SingleThreadedExecutor, timeout_s: float, what: str,
          group: ProcessGroup) -> None:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        ex.spin_once(timeout_sec=0.05)
        if cond():  # type: ignore[operator]
            return
    raise SystemExit(f'bench_cpu: timed out after {timeout_s} s waiting for {what}\n'
                     f'{group.dump()}')


def measure(windows: int, window_s: float, cmd_hz: float, extra: list[str],
            py_spy: str | None = None) -> list[float]:
    """CPU of one core [%] of driver_node in each window.

    With ``py_spy`` (a file name), py-spy samples the driver during one extra window first and
    writes its collapsed stacks there (``py-spy record --format raw``).
    """
    tmp = Path(tempfile.mkdtemp(prefix='apf_cpu_'))
    link = tmp / 'mcu'
    group = ProcessGroup(log_dir=tmp)  # logs: tmp/mock_mcu.log, tmp/driver.log, tmp/py-spy.log
    try:
        mock = group.start([sys.executable, '-m', 'apf_base_driver.mock_mcu', '--link', str(link)],
                           'mock_mcu')
        group.wait_for(link.exists, 30.0, 'mock_mcu to create its pty link', needs=[mock])
        prof = os.environ.get('APF_BENCH_CPROFILE')  # a file: profile the driver (slower)
        drv = group.start(
            [sys.executable, *(['-m', 'cProfile', '-o', prof] if prof else []),
             '-m', 'apf_base_driver.driver_node', '--ros-args', '-p',
             f'port:={link}', *extra], 'driver')
        rclpy.init()
        node = rclpy.create_node('bench_cpu_cmd')
        state: list[StepperState] = []
        sub_state = node.create_subscription(StepperState, 'base/state', state.append, 10)
        pub = node.create_publisher(Twist, 'cmd_vel', 1)
        k = [0]

        def publish() -> None:
            k[0] += 1
            msg = Twist()
            msg.linear.x = 0.2 + 0.02 * math.sin(k[0] * 0.1)
            msg.angular.z = 0.3 * math.sin(k[0] * 0.05)
            pub.publish(msg)

        node.create_timer(1.0 / cmd_hz, publish)
        ex = SingleThreadedExecutor()
        ex.add_node(node)
        _wait(lambda: any(s.link_up and max(abs(r) for r in s.rate_steps_per_s) > 200
                          for s in state[-5:]), ex, 30.0, 'the wheels to turn', group)
        # Then listen as the planner does: odom only (base/state is for people and tests).
        node.destroy_subscription(sub_state)
        odom: list[int] = []
        node.create_subscription(Odometry, 'odom', lambda m: odom.append(1), 10)
        if py_spy:
            spy = group.start(['py-spy', 'record', '--format', 'raw', '-o', py_spy, '-d',
                               str(max(1, round(window_s))), '-p', str(drv.pid)], 'py-spy')
            while spy.alive():
                ex.spin_once(timeout_sec=0.05)
        out = []
        for _ in range(windows):
            c0, t0 = cpu_s(drv.pid), time.monotonic()
            end = t0 + window_s
            while time.monotonic() < end:
                ex.spin_once(timeout_sec=0.05)
            out.append(100.0 * (cpu_s(drv.pid) - c0) / (time.monotonic() - t0))
        ex.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
        return out
    finally:
        for proc in reversed(group.procs):  # one by one, the driver before the mock: it sends
            group.stop(proc)                # zero + ESTOP to a live MCU


def _private_domain() -> None:
    """A ROS domain no other run uses (the repo's tools/ros_domain.py), unless one is set."""
    if os.environ.get('ROS_DOMAIN_ID'):
        return
    tools = Path(__file__).resolve().parents[3] / 'tools'
    if (tools / 'ros_domain.py').exists():
        sys.path.insert(0, str(tools))
        import ros_domain  # noqa: PLC0415 - found at run time: an flock-held domain ID

        os.environ['ROS_DOMAIN_ID'] = str(ros_domain.reserve_for_process())


def main(argv: list[str] | None = None) -> None:
    """Run the measurement and print the table."""
    ap = cli.Parser(prog='python -m apf_base_driver.bench_cpu',
                    description=__doc__.split('\n\n')[0])
    ap.add_argument('--windows', type=cli.int_in(1, 20), default=3, help='measurement windows')
    ap.add_argument('--window-s', type=cli.float_in(0.5, 600.0), default=5.0,
                    help='length of one window [s]')
    ap.add_argument('--cmd-hz', type=cli.float_in(1.0, 1000.0), default=20.0,
                    help='cmd_vel rate [Hz]')
    ap.add_argument('--py-spy', metavar='FILE', type=cli.nonempty,
                    help='first profile the driver with py-spy into FILE (collapsed stacks)')
    ap.add_argument('driver_args', nargs='*', help='extra --ros-args for driver_node')
    a = ap.parse_args(argv)
    _private_domain()
    res = measure(a.windows, a.window_s, a.cmd_hz, a.driver_args, a.py_spy)
    print(f'## driver_node CPU (mock_mcu pty, cmd_vel {a.cmd_hz:g} Hz, {a.window_s:g} s windows)'
          '\n')
    print('| window | CPU of one core [%] |\n|---|---|')
    for i, v in enumerate(res):
        print(f'| {i + 1} | {v:.1f} |')
    print(f'| mean | {sum(res) / len(res):.1f} |')


if __name__ == '__main__':
    main()
