"""Print the first N apf_msgs/Detections received on /apf/detections as JSON lines, then exit.

Exits 3 if nothing arrives within the timeout given as the second argument [s].
"""
from __future__ import annotations

import json
import sys
import time

import rclpy

from apf_msgs.msg import Detections


def main() -> None:
    count, timeout_s = int(sys.argv[1]), float(sys.argv[2])
    rclpy.init()
    node = rclpy.create_node('detections_listener')
    got: list[Detections] = []
    node.create_subscription(Detections, '/apf/detections', got.append, 10)
    deadline = time.monotonic() + timeout_s
    while len(got) < count and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)
    for msg in got[:count]:
        print(json.dumps({
            'frame_id': msg.header.frame_id,
            'objects': [{'kind': o.kind, 'x': o.position.x, 'y': o.position.y, 'z': o.position.z,
                         'radius': o.radius, 'confidence': o.confidence,
                         'u': o.pixel.x, 'v': o.pixel.y} for o in msg.objects],
        }), flush=True)
    node.destroy_node()
    rclpy.try_shutdown()
    sys.exit(0 if len(got) >= count else 3)


if __name__ == '__main__':
    main()
