"""Subscribe (raw bytes) to topics and log every arrival, for the bag playback tests.

Usage: bag_probe.py LOG.jsonl TOPIC:TYPE[:best_effort] ... [--count N] [--timeout S]

Logs one JSON line per message {"topic", "t_ns" (CLOCK_MONOTONIC at the callback), "src_ns" (the
DDS source timestamp: when the publisher wrote it), "cdr" (hex)}.
Prints "ready" once every subscription exists; exits 0 after N messages in total, 3 on timeout.
"""
from __future__ import annotations

import argparse
import importlib
import json
import sys
import time

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.qos import QoSProfile, ReliabilityPolicy


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument('log')
    ap.add_argument('topics', nargs='+')
    ap.add_argument('--count', type=int, required=True)
    ap.add_argument('--timeout', type=float, default=30.0)
    ns = ap.parse_args()
    rclpy.init()
    node = rclpy.create_node('bag_probe')
    out = open(ns.log, 'w', buffering=1)
    got = 0

    def make_cb(topic: str):
        def cb(data: bytes, info: dict) -> None:
            nonlocal got
            t_ns = time.monotonic_ns()
            out.write(json.dumps({'topic': topic, 't_ns': t_ns, 'src_ns': info['source_timestamp'],
                                  'cdr': data.hex()}) + '\n')
            got += 1
        return cb

    for spec in ns.topics:
        topic, msgtype, *rest = spec.split(':')
        pkg, _, name = msgtype.rpartition('/msg/')
        cls = getattr(importlib.import_module(f'{pkg}.msg'), name)
        qos = QoSProfile(depth=1000)
        if rest and rest[0] == 'best_effort':
            qos.reliability = ReliabilityPolicy.BEST_EFFORT
        node.create_subscription(cls, topic, make_cb(topic), qos, raw=True)
    print('ready', flush=True)
    deadline = time.monotonic() + ns.timeout
    rc = 3
    try:
        while time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.05)
            if got >= ns.count:
                rc = 0
                break
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        out.close()
        node.destroy_node()
        rclpy.try_shutdown()
    return rc


if __name__ == '__main__':
    sys.exit(main())
