"""Publish a forward Twist on /cmd_vel until /base/state reports the wanted step rates.

Usage: drive_until_rates.py VX_MPS TIMEOUT_S RATE0 RATE1 RATE2 RATE3
Prints one JSON line per milestone ({"link_up": ...}, {"rates": [...]}) and {"done": true} once
the driver reports link up, enabled and the wanted rates; exits 0 then, 3 on timeout.
"""
from __future__ import annotations

import json
import math
import sys
import time

import rclpy
from geometry_msgs.msg import Twist
from rclpy.qos import QoSProfile, ReliabilityPolicy

from apf_msgs.msg import StepperState


def _args() -> tuple[float, float, tuple[int, ...]]:
    """VX_MPS, TIMEOUT_S, the four rates; a bad one exits 2 with one line saying why."""
    try:
        if len(sys.argv) != 7:
            raise ValueError(f'expected 6 arguments, got {len(sys.argv) - 1}')
        vx, timeout_s = float(sys.argv[1]), float(sys.argv[2])
        want = tuple(int(a) for a in sys.argv[3:7])
        if not (math.isfinite(vx) and abs(vx) <= 10.0):
            raise ValueError(f'VX_MPS must be a finite speed within ±10 m/s, got {sys.argv[1]}')
        if not (math.isfinite(timeout_s) and 0.0 < timeout_s <= 600.0):
            raise ValueError(f'TIMEOUT_S must be in (0, 600], got {sys.argv[2]}')
    except ValueError as exc:
        print(f'drive_until_rates.py: error: {exc}; {__doc__.splitlines()[2]}', file=sys.stderr)
        raise SystemExit(2) from None
    return vx, timeout_s, want


def main() -> None:
    vx, timeout_s, want = _args()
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
