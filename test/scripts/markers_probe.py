"""Print the planner's obstacle tracks from /apf/markers as JSON lines until SIGTERM.

One line per MarkerArray: ``{"t": stamp [s], "tracks": [[id, x, y, radius], ...]}`` (odom frame,
namespace ``obstacles``), so a test can tell how many tracks there were and whether they kept
their identities.
"""
from __future__ import annotations

import json
import signal
import sys

import rclpy
from visualization_msgs.msg import Marker, MarkerArray


def main() -> None:
    rclpy.init()
    node = rclpy.create_node('markers_probe')
    stop = []
    signal.signal(signal.SIGTERM, lambda *_: stop.append(1))

    def on_markers(msg: MarkerArray) -> None:
        tracks = [[m.id, round(m.pose.position.x, 4), round(m.pose.position.y, 4),
                   round(0.5 * m.scale.x, 4)]
                  for m in msg.markers if m.ns == 'obstacles' and m.action == Marker.ADD]
        stamps = [m.header.stamp for m in msg.markers if m.ns == 'obstacles']
        t = stamps[0].sec + 1e-9 * stamps[0].nanosec if stamps else None
        print(json.dumps({'t': t, 'tracks': tracks}), flush=True)

    node.create_subscription(MarkerArray, '/apf/markers', on_markers, 10)
    while not stop:
        rclpy.spin_once(node, timeout_sec=0.05)
    node.destroy_node()
    rclpy.try_shutdown()
    sys.exit(0)


if __name__ == '__main__':
    main()
