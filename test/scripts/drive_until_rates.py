"""Publish a forward Twist on /cmd_vel until /base/state reports the wanted step rates.

Usage: drive_until_rates.py VX_MPS TIMEOUT_S RATE0 RATE1 RATE2 RATE3
Prints one JSON line per milestone ({"link_up": ...}, {"rates": [...]}) and {"done": true} once
the driver reports link up, enabled and the wanted rates; exits 0 then, 3 on timeout.
"""
from __future__ import annotations

import json
import sys
import time

import rclpy
from geometry_msgs.msg import Twist
from rclpy.qos import QoSProfile, ReliabilityPolicy

from apf_msgs.msg import StepperState


def main() -> None:
    vx, timeout_s = float(sys.argv[1]), float(sys.argv[2])
    want = tuple(int(a) for a in sys.argv[3:7])
    rclpy.init()
    node = rclpy.create_node('drive_until_rates')
    states: list[StepperState] = []
    reliable = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    node.create_subscription(StepperState, '/base/state', states.append, reliable)
    pub = node.create_publisher(Twist, '/cmd_vel', QoSProfile(
        depth=1, reliability=ReliabilityPolicy.RELIABLE))
    deadline = time.monotonic() + timeout_s
    linked = done = False
    while time.monotonic() < deadline and not done:
        rclpy.spin_once(node, timeout_sec=0.05)
        if not states:
            continue
        st = states[-1]
        if not linked and st.link_up and st.enabled:
            linked = True
            print(json.dumps({'link_up': True}), flush=True)
        if linked:
            msg = Twist()
            msg.linear.x = vx
            pub.publish(msg)
            rates = tuple(round(r) for r in st.rate_steps_per_s)
            done = rates == want
    last = [float(r) for r in states[-1].rate_steps_per_s] if states else None
    print(json.dumps({'done': done, 'last': last}),
          flush=True)
    node.destroy_node()
    rclpy.try_shutdown()
    sys.exit(0 if done else 3)


if __name__ == '__main__':
    main()
