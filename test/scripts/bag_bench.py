"""Benchmark ``apf_bag record`` and ``play`` with camera-sized images; prints a Markdown table.

    source env.sh && python test/scripts/bag_bench.py [--seconds 4] [--sizes 320x240 640x480]

For each image size: a publisher sends bgr8 images (reliable, depth 100) at ``--rate`` Hz for
``--seconds``; the recorder (mcap) records them. Reported: messages recorded / sent, the
recorder's CPU time per second of recording (user+system from /proc), and the bag size. Then the
bag is played back as fast as possible (``--rate 0``) to a subscriber, which reports how many
arrived and the wall time. Runs on a private ROS domain.
"""
from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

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


def cpu_s(pid: int) -> float:
    fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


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
    with tempfile.TemporaryDirectory() as tmp:
        for size in ns.sizes:
            w, h = (int(x) for x in size.split('x'))
            bag = Path(tmp) / f'bench_{size}'
            rec = subprocess.Popen([sys.executable, '-m', 'apf_bag', 'record', '-o',
                                    str(bag), '/camera/image_raw'], env=env,
                                   stderr=subprocess.PIPE, text=True)
            talker = subprocess.run([sys.executable, '-c', TALKER, str(w), str(h), str(ns.rate),
                                     str(ns.seconds)], env=env, capture_output=True, text=True,
                                    check=True)
            sent = int(talker.stdout.split()[0])
            cpu = cpu_s(rec.pid)
            rec.send_signal(signal.SIGTERM)
            _, err = rec.communicate(timeout=30)
            line = next(x for x in err.splitlines() if x.startswith('recorded '))
            recorded = int(line.split()[1])
            size_mb = sum(f.stat().st_size for f in bag.iterdir()) / 1e6
            lis = subprocess.Popen([sys.executable, '-c', LISTENER, str(recorded)], env=env,
                                   stdout=subprocess.PIPE, text=True)
            assert lis.stdout is not None
            lis.stdout.readline()
            t0 = time.monotonic()
            subprocess.run([sys.executable, '-m', 'apf_bag', 'play', str(bag),
                            '--rate', '0', '--wait-for-subscribers', '30', '--delay', '0.3'],
                           env=env, check=True, capture_output=True)
            play_s = time.monotonic() - t0 - 0.3
            out, _ = lis.communicate(timeout=90)
            got, span = out.split()[:2]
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
