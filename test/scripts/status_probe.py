"""Print the planner's state changes on /apf/status and the /replay/cmd_vel count, as JSON lines.

Exits 0 as soon as the planner reports REACHED, 3 if that does not happen within the timeout [s]
given as the first argument.
"""
from __future__ import annotations

import json
import sys
import time

import rclpy
from geometry_msgs.msg import Twist

from apf_msgs.msg import PlannerStatus


def main() -> None:
    timeout_s = float(sys.argv[1])
    rclpy.init()
    node = rclpy.create_node('status_probe')
    states: list[int] = []
    commands: list[Twist] = []

    def on_status(msg: PlannerStatus) -> None:
        if not states or states[-1] != msg.state:
            states.append(msg.state)
            print(json.dumps({'state': msg.state, 'detail': msg.detail,
                              'commands': len(commands)}), flush=True)

    node.create_subscription(PlannerStatus, '/apf/status', on_status, 10)
    node.create_subscription(Twist, '/replay/cmd_vel', commands.append, 10)
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline and PlannerStatus.REACHED not in states:
        rclpy.spin_once(node, timeout_sec=0.05)
    print(json.dumps({'states': states, 'commands': len(commands)}), flush=True)
    node.destroy_node()
    rclpy.try_shutdown()
    sys.exit(0 if PlannerStatus.REACHED in states else 3)


if __name__ == '__main__':
    main()
