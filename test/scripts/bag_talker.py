"""Publish numbered messages for the bag tests and log each one (seq, send time, CDR bytes).

Usage: bag_talker.py LOG.jsonl [--count N] [--period S] [--late-odom-s S]

Topics: /apf/detections (apf_msgs/Detections, reliable), /camera/image_raw (sensor_msgs/Image,
sensor-data QoS: best effort) and /odom (nav_msgs/Odometry, reliable; its publisher is created
``--late-odom-s`` after start, to test that the recorder picks up topics appearing later). Each
topic starts publishing only once a subscriber has matched, then sends ``--count`` messages
(0 = until SIGTERM) every ``--period`` seconds. Every published message is logged as one JSON line
{"topic", "seq", "t_ns" (CLOCK_MONOTONIC), "cdr" (hex of rclpy's serialization)}; "done" is
printed on stdout when all counts are reached.
"""
from __future__ import annotations

import argparse
import json
import time

import rclpy
from nav_msgs.msg import Odometry
from rclpy.executors import ExternalShutdownException
from rclpy.qos import QoSProfile, qos_profile_sensor_data
from rclpy.serialization import serialize_message
from sensor_msgs.msg import Image

from apf_msgs.msg import DetectedObject, Detections


def detections(seq: int) -> Detections:
    msg = Detections()
    msg.header.frame_id = 'base_link'
    msg.header.stamp.sec, msg.header.stamp.nanosec = 100 + seq // 10, (seq % 10) * 100_000_000
    obj = DetectedObject(kind=DetectedObject.OBSTACLE, radius=0.05 + 0.001 * seq, confidence=0.5)
    obj.position.x, obj.position.y, obj.position.z = 1.0 + seq, -0.5 * seq, float(seq)
    obj.truncated = seq % 2 == 1
    msg.objects = [obj, DetectedObject(kind=DetectedObject.TARGET, area_px=float(seq * seq))]
    return msg


def image(seq: int) -> Image:
    msg = Image(height=12, width=16, encoding='bgr8', step=48)
    msg.header.frame_id = 'camera_optical'
    msg.data = bytes((seq + i) % 256 for i in range(12 * 48))
    return msg


def odom(seq: int) -> Odometry:
    msg = Odometry(child_frame_id='base_link')
    msg.header.frame_id = 'odom'
    msg.pose.pose.position.x = 0.01 * seq
    msg.twist.twist.angular.z = -0.1 * seq
    msg.pose.covariance[0] = float(seq)
    return msg


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument('log')
    ap.add_argument('--count', type=int, default=0)
    ap.add_argument('--period', type=float, default=0.02)
    ap.add_argument('--late-odom-s', type=float, default=0.0)
    ap.add_argument('--only-detections', action='store_true')
    ns = ap.parse_args()
    rclpy.init()
    node = rclpy.create_node('bag_talker')
    log = open(ns.log, 'w', buffering=1)
    makers = {'/apf/detections': (Detections, detections, QoSProfile(depth=10)),
              '/camera/image_raw': (Image, image, qos_profile_sensor_data),
              '/odom': (Odometry, odom, QoSProfile(depth=10))}
    if ns.only_detections:
        makers = {'/apf/detections': makers['/apf/detections']}
    pubs: dict[str, object] = {}
    seqs = dict.fromkeys(makers, 0)
    start = time.monotonic()
    announced = False

    def tick() -> None:
        nonlocal announced
        for topic, (cls, make, qos) in makers.items():
            if topic not in pubs:
                if topic == '/odom' and time.monotonic() - start < ns.late_odom_s:
                    continue
                pubs[topic] = node.create_publisher(cls, topic, qos)
            pub = pubs[topic]
            if pub.get_subscription_count() == 0 or (ns.count and seqs[topic] >= ns.count):
                continue
            msg = make(seqs[topic])
            pub.publish(msg)
            log.write(json.dumps({'topic': topic, 'seq': seqs[topic], 't_ns': time.monotonic_ns(),
                                  'cdr': serialize_message(msg).hex()}) + '\n')
            seqs[topic] += 1
        if ns.count and not announced and all(s >= ns.count for s in seqs.values()):
            print('done', flush=True)
            announced = True

    node.create_timer(ns.period, tick)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        log.close()
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
