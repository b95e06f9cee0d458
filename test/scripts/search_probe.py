"""Print the planner's state changes (/apf/status) and every /cmd_vel, as JSON lines.

Usage: ``search_probe.py TIMEOUT_S QUIET_S``. Exits 0 once the planner has reported a stop whose
detail starts with ``searched`` and QUIET_S seconds have passed since (to count what follows), 3
if that does not happen within TIMEOUT_S.
"""
from __future__ import annotations

import json
import sys
import time

import rclpy
from geometry_msgs.msg import Twist

from apf_msgs.msg import PlannerStatus


def main() -> None:
    timeout_s, quiet_s = float(sys.argv[1]), float(sys.argv[2])
    rclpy.init()
    node = rclpy.create_node('search_probe')
    last: list[tuple[int, str]] = []
    stopped_at: list[float] = []

    def on_status(msg: PlannerStatus) -> None:
        key = (int(msg.state), msg.detail.split(':')[0])
        if not last or last[-1] != key:
            last.append(key)
            print(json.dumps({'t': time.monotonic(), 'state': int(msg.state),
                              'detail': msg.detail}), flush=True)
        if msg.detail.startswith('searched') and not stopped_at:
            stopped_at.append(time.monotonic())

    def on_cmd(msg: Twist) -> None:
        print(json.dumps({'t': time.monotonic(), 'cmd': [msg.linear.x, msg.linear.y,
                                                         msg.angular.z]}), flush=True)

    node.create_subscription(PlannerStatus, 'apf/status', on_status, 10)
    node.create_subscription(Twist, 'cmd_vel', on_cmd, 10)
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if stopped_at and time.monotonic() - stopped_at[0] > quiet_s:
            break
        rclpy.spin_once(node, timeout_sec=0.05)
    node.destroy_node()
    rclpy.try_shutdown()
    sys.exit(0 if stopped_at else 3)


if __name__ == '__main__':
    main()
