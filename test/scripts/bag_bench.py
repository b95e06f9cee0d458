"""Benchmark ``apf_bag record`` and ``play`` with camera-sized images; prints a Markdown table.

    source env.sh && python test/scripts/bag_bench.py [--seconds 4] [--sizes 320x240 640x480]

For each image size: a publisher sends bgr8 images (reliable, depth 100) at ``--rate`` Hz for
``--seconds``; the recorder (mcap) records them. Reported: messages recorded / sent, the
recorder's CPU time per second of recording (user+system from /proc), and the bag size. Then the
bag is played back as fast as possible (``--rate 0``) to a subscriber, which reports how many
arrived and the wall time. Runs on a private ROS domain; the recorder and the listener run under
the stack's harness (:mod:`apf_common.processes`).
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from apf_common.processes import ProcessGroup

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO / 'tools'))

import ros_domain  # noqa: E402

TALKER = '''
import sys, time, rclpy
from rclpy.qos import QoSProfile
from sensor_msgs.msg import Image
w, h, rate, seconds = int(sys.argv[1]), int(sys.argv[2]), float(sys.argv[3]), float(sys.argv[4])
rclpy.init(); node = rclpy.create_node('bench_talker')
pub = node.create_publisher(Image, '/camera/image_raw', QoSProfile(depth=100))
msg = Image(height=h, width=w, encoding='bgr8', step=3 * w)
msg.data = bytes(range(256)) * (h * w * 3 // 256) + bytes(h * w * 3 % 256)
t = time.monotonic() + 30
while pub.get_subscription_count() == 0 and time.monotonic() < t:
    time.sleep(0.01)
time.sleep(0.3)  # let the subscriber side of the match complete too
n, t0 = 0, time.monotonic()
while time.monotonic() - t0 < seconds:
    msg.header.stamp = node.get_clock().now().to_msg()
    pub.publish(msg); n += 1
    time.sleep(max(0.0, t0 + n / rate - time.monotonic()))
print(n, flush=True)
time.sleep(1.0)
'''

LISTENER = '''
import sys, time, rclpy
from rclpy.qos import QoSProfile
from sensor_msgs.msg import Image
want = int(sys.argv[1]); got = [0]; first = [0.0]; last = [0.0]
rclpy.init(); node = rclpy.create_node('bench_listener')
def cb(data):
    if not got[0]: first[0] = time.monotonic()
    got[0] += 1; last[0] = time.monotonic()
node.create_subscription(Image, '/camera/image_raw', cb, QoSProfile(depth=1000), raw=True)
print('ready', flush=True)
t = time.monotonic() + 60
while got[0] < want and time.monotonic() < t:
    rclpy.spin_once(node, timeout_sec=0.5)
print(got[0], last[0] - first[0], flush=True)
'''


RECORDER_STOP_S = 30.0  # bound for the recorder to close its bag after SIGTERM [s]
LISTENER_UP_S = 60.0  # bound for the listener to subscribe [s]
LISTENER_DONE_S = 90.0  # bound for the listener to report after the play [s]


def cpu_s(pid: int) -> float:
    fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def is_count(line: str) -> bool:
    """The listener's last line: messages received and the span they arrived in [s]."""
    words = line.split()
    try:
        int(words[0]), float(words[1])
    except (ValueError, IndexError):
        return False
    return len(words) == 2


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument('--seconds', type=float, default=4.0)
    ap.add_argument('--rate', type=float, default=30.0)
    ap.add_argument('--sizes', nargs='+', default=['320x240', '640x480'])
    ns = ap.parse_args()
    res = ros_domain.reserve()
    env = dict(os.environ, ROS_DOMAIN_ID=str(res.domain_id),
               ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', PYTHONUNBUFFERED='1')
    rows = []
    with tempfile.TemporaryDirectory() as tmp, ProcessGroup(env, Path(tmp) / 'logs') as group:
        for size in ns.sizes:
            w, h = (int(x) for x in size.split('x'))
            bag = Path(tmp) / f'bench_{size}'
            rec = group.start([sys.executable, '-m', 'apf_bag', 'record', '-o', bag,
                               '/camera/image_raw'], f'record_{size}')
            talker = subprocess.run([sys.executable, '-c', TALKER, str(w), str(h), str(ns.rate),
                                     str(ns.seconds)], env=env, capture_output=True, text=True,
                                    check=True)
            sent = int(talker.stdout.split()[0])
            cpu = cpu_s(rec.pid)
            if group.stop(rec, timeout_s=RECORDER_STOP_S) != 0:
                raise SystemExit(f'bag_bench: the recorder failed\n{group.dump()}')
            line = next(x for x in rec.lines_since()[0] if x.startswith('recorded '))
            recorded = int(line.split()[1])
            size_mb = sum(f.stat().st_size for f in bag.iterdir()) / 1e6
            lis = group.start([sys.executable, '-c', LISTENER, str(recorded)], f'listen_{size}')
            group.wait_for_line(lis, lambda s: s == 'ready', LISTENER_UP_S, 'the listener')
            t0 = time.monotonic()
            subprocess.run([sys.executable, '-m', 'apf_bag', 'play', str(bag),
                            '--rate', '0', '--wait-for-subscribers', '30', '--delay', '0.3'],
                           env=env, check=True, capture_output=True)
            play_s = time.monotonic() - t0 - 0.3
            group.wait_exit(lis, LISTENER_DONE_S)
            got, span = group.wait_for_line(lis, is_count, 5.0, 'the count').split()
            rows.append((size, ns.rate, sent, recorded, cpu / ns.seconds, size_mb,
                         int(got), float(span), play_s))
    res.release()
    print('| image | rate [Hz] | sent | recorded | recorder CPU [s/s] | bag [MB] | '
          'fast play: received | fast play: span [s] | play process wall [s] |')
    print('|---|---|---|---|---|---|---|---|---|')
    for r in rows:
        print(f'| {r[0]} bgr8 | {r[1]:.0f} | {r[2]} | {r[3]} | {r[4]:.2f} | {r[5]:.1f} | '
              f'{r[6]} | {r[7]:.2f} | {r[8]:.2f} |')
    return 0


if __name__ == '__main__':
    sys.exit(main())
