"""``apf_bag record|play`` as separate processes over real DDS: what a user would see.

- record: live topics from a talker process (reliable custom type, best-effort image, a topic that
  appears later) come back from the bag with equal content; SIGTERM/SIGINT mid-stream leave a valid
  bag holding every message received up to the signal.
- play: a subscriber process receives the recorded sequence, with the recorded inter-message
  timing at rate 1.0; --topics/--remap/--start-offset/--rate/--clock/--loop do what they say.
"""
from __future__ import annotations

import json
import random
import signal
import subprocess
import sys
import time
from dataclasses import fields, is_dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from apf_bag.typedefs import TypeRegistry
from rosbags.rosbag2 import Reader, StoragePlugin, Writer

SCRIPTS = Path(__file__).resolve().parent / 'scripts'
BAG = [sys.executable, '-m', 'apf_bag']
REG = TypeRegistry()
for _t in ('apf_msgs/msg/Detections', 'nav_msgs/msg/Odometry', 'sensor_msgs/msg/Image'):
    REG.ensure(_t)
TYPES = {'/apf/detections': 'apf_msgs/msg/Detections', '/odom': 'nav_msgs/msg/Odometry',
         '/camera/image_raw': 'sensor_msgs/msg/Image'}


def plain(obj: Any) -> Any:
    """A rosbags message as nested builtins, so two decodings compare with ==."""
    if is_dataclass(obj):
        return {f.name: plain(getattr(obj, f.name)) for f in fields(obj)}
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, list):
        return [plain(x) for x in obj]
    return obj


def decode(topic: str, data: bytes) -> Any:
    return plain(REG.typestore.deserialize_cdr(data, TYPES[topic]))


def jsonl(path: Path) -> list[dict[str, Any]]:
    if not path.exists():
        return []
    return [json.loads(line) for line in path.read_text().splitlines() if line.endswith('}')]


def bag_messages(bag: Path) -> list[tuple[str, int, bytes]]:
    with Reader(bag) as r:
        return [(c.topic, t, bytes(d)) for c, t, d in r.messages()]


def recorded_count(log: str) -> int:
    line = next(x for x in log.splitlines() if x.startswith('recorded '))
    return int(line.split()[1])


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_record_round_trip(procs, tmp_path: Path, storage: str) -> None:
    bag, talk_log = tmp_path / 'run', tmp_path / 'talker.jsonl'
    extra = ['--max-bag-size', '20000'] if storage == 'sqlite3' else []
    rec = procs.start([*BAG, 'record', '-o', bag, '-s', storage, *extra,
                       '/apf/detections', '/camera/image_raw', '/odom'], 'recorder')
    talker = procs.start([sys.executable, SCRIPTS / 'bag_talker.py', talk_log, '--count', '40',
                          '--late-odom-s', '1.0'], 'talker')
    procs.wait_for(lambda: 'done' in procs.log(talker), 40, 'the talker to publish 40 of each')
    assert procs.terminate(rec) == 0, procs.dump()

    published: dict[str, list[bytes]] = {}
    for m in jsonl(talk_log):
        published.setdefault(m['topic'], []).append(bytes.fromhex(m['cdr']))
    got: dict[str, list[bytes]] = {}
    for topic, _, data in bag_messages(bag):
        got.setdefault(topic, []).append(data)
    for topic in ('/apf/detections', '/odom'):  # reliable: every message, in order, equal
        assert [decode(topic, d) for d in got[topic]] == [decode(topic, d)
                                                         for d in published[topic]], topic
    # Best effort (sensor data QoS): what was recorded is what was sent, in order, and on
    # loopback (nearly) all of it.
    images = [decode('/camera/image_raw', d) for d in got['/camera/image_raw']]
    sent = [decode('/camera/image_raw', d) for d in published['/camera/image_raw']]
    it = iter(sent)
    assert all(any(x == y for y in it) for x in images)
    assert len(images) >= 36, f'{len(images)} of 40 best-effort images recorded'

    meta = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    qos = {t['topic_metadata']['name']: t['topic_metadata']['offered_qos_profiles'][0]
           for t in meta['topics_with_message_count']}
    assert qos['/camera/image_raw']['reliability'] == 'best_effort'
    assert qos['/apf/detections']['reliability'] == 'reliable'
    assert meta['message_count'] == sum(map(len, got.values())) == recorded_count(procs.log(rec))
    if storage == 'sqlite3':
        assert len(meta['relative_file_paths']) >= 2, 'expected --max-bag-size to split'


@pytest.mark.parametrize(('signum', 'storage'), [(signal.SIGTERM, 'mcap'), (signal.SIGINT, 'mcap'),
                                                 (signal.SIGTERM, 'sqlite3')])
def test_signal_mid_stream_leaves_a_complete_bag(procs, tmp_path: Path, signum: int,
                                                 storage: str) -> None:
    bag, talk_log = tmp_path / 'run', tmp_path / 'talker.jsonl'
    rec = procs.start([*BAG, 'record', '-o', bag, '--all', '-s', storage], 'recorder')
    procs.start([sys.executable, SCRIPTS / 'bag_talker.py', talk_log, '--only-detections',
                 '--period', '0.01'], 'talker')
    procs.wait_for(lambda: len(jsonl(talk_log)) >= 100, 40, '1 s of the 100 Hz stream')
    t_signal_ns = time.monotonic_ns()
    procs.managed(rec).signal(signum)
    try:
        assert rec.wait(15) == 0, procs.dump()
    except subprocess.TimeoutExpired:
        pytest.fail(f'recorder did not exit on {signal.Signals(signum).name}\n{procs.dump()}')

    info = subprocess.run([*BAG, 'info', str(bag)], capture_output=True, text=True, check=False)
    assert info.returncode == 0, info.stderr
    seqs = [round(decode(t, d)['objects'][0]['position']['z'])
            for t, _, d in bag_messages(bag) if t == '/apf/detections']
    assert seqs == list(range(seqs[0], seqs[0] + len(seqs))), 'a gap in the recorded stream'
    # Everything published up to shortly before the signal is in the bag (20 ms for delivery).
    before = [m['seq'] for m in jsonl(talk_log) if m['t_ns'] < t_signal_ns - 20_000_000]
    assert seqs[-1] >= before[-1], (seqs[-1], before[-1])
    # The talker starts when it sees the recorder; messages sent before the recorder's side of
    # the match completes are repaired from the talker's history (depth 10 = 0.1 s at 100 Hz).
    assert seqs[0] <= 20, f'first recorded seq {seqs[0]}: the start of the stream was lost'
    assert recorded_count(procs.log(rec)) == len(bag_messages(bag))


def synthetic_bag(path: Path, gaps_ms: list[float], with_odom: bool = True
                  ) -> list[tuple[str, int, bytes]]:
    """A bag of numbered Detections (and Odometry) with the given gaps; returns what it holds."""
    ts = REG.typestore
    T = ts.types
    written = []
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        conns = {t: w.add_connection(t, TYPES[t], typestore=ts)
                 for t in (('/apf/detections', '/odom') if with_odom else ('/apf/detections',))}
        stamp = 1_700_000_000 * 10**9
        for i, gap in enumerate(gaps_ms):
            stamp += round(gap * 1e6)
            topic = '/odom' if with_odom and i % 3 == 2 else '/apf/detections'
            hdr = T['std_msgs/msg/Header'](stamp=T['builtin_interfaces/msg/Time'](
                sec=i, nanosec=0), frame_id='base_link')
            if topic == '/odom':
                msg = T['nav_msgs/msg/Odometry'](
                    header=hdr, child_frame_id='base_link',
                    pose=T['geometry_msgs/msg/PoseWithCovariance'](
                        pose=T['geometry_msgs/msg/Pose'](
                            position=T['geometry_msgs/msg/Point'](x=float(i), y=0.0, z=0.0),
                            orientation=T['geometry_msgs/msg/Quaternion'](
                                x=0.0, y=0.0, z=0.0, w=1.0)),
                        covariance=np.zeros(36)),
                    twist=T['geometry_msgs/msg/TwistWithCovariance'](
                        twist=T['geometry_msgs/msg/Twist'](
                            linear=T['geometry_msgs/msg/Vector3'](x=0.0, y=0.0, z=0.0),
                            angular=T['geometry_msgs/msg/Vector3'](x=0.0, y=0.0, z=0.0)),
                        covariance=np.zeros(36)))
            else:
                msg = T['apf_msgs/msg/Detections'](header=hdr, objects=[])
            data = bytes(ts.serialize_cdr(msg, TYPES[topic]))
            w.write(conns[topic], stamp, data)
            written.append((topic, stamp, data))
    return written


def _probe(procs, log: Path, specs: list[str], count: int):  # type: ignore[no-untyped-def]
    probe = procs.start([sys.executable, SCRIPTS / 'bag_probe.py', log, *specs,
                         '--count', str(count), '--timeout', '90'], 'probe')
    procs.wait_for(lambda: 'ready' in procs.log(probe), 30, 'the probe to subscribe')
    return probe


def test_play_reproduces_sequence_and_timing(procs, tmp_path: Path) -> None:
    rng = random.Random(8)
    gaps = [0.0] + [rng.uniform(5.0, 60.0) for _ in range(119)]  # ~4 s, irregular
    bag, log = tmp_path / 'synthetic', tmp_path / 'probe.jsonl'
    written = synthetic_bag(bag, gaps)
    probe = _probe(procs, log, ['/apf/detections:apf_msgs/msg/Detections',
                                '/odom:nav_msgs/msg/Odometry'], len(written))
    # --delay: Fast DDS completes the subscriber's side of the match a little after the player
    # sees it; reliable messages sent in between arrive ~100 ms late (repaired), see
    # src/apf_bag/README.md.
    player = procs.start([*BAG, 'play', bag, '--wait-for-subscribers', '30', '--delay', '0.3'],
                         'player')
    assert probe.wait(90) == 0, procs.dump()
    assert player.wait(30) == 0, procs.dump()

    got = jsonl(log)
    for topic in ('/apf/detections', '/odom'):
        assert [bytes.fromhex(m['cdr']) for m in got if m['topic'] == topic] == \
            [d for t, _, d in written if t == topic], f'{topic}: sequence differs'
    by_data = {bytes.fromhex(m['cdr']): m for m in got}
    recorded_ms = np.diff([s for _, s, _ in written]) / 1e6
    # sent: DDS source timestamps (the player's timing on the wire); arrived: the subscriber's
    # callback times (adds the subscriber's own scheduling delays).
    sent_err = np.abs(np.diff([by_data[d]['src_ns'] for _, _, d in written]) / 1e6 - recorded_ms)
    arr_err = np.abs(np.diff([by_data[d]['t_ns'] for _, _, d in written]) / 1e6 - recorded_ms)

    def stats(e: np.ndarray) -> str:
        return (f'median {np.median(e):.2f} ms, p95 {np.percentile(e, 95):.2f} ms, max '
                f'{e.max():.2f} ms, {np.mean(e <= 5.0):.0%} within 5 ms')

    summary = (f'inter-message timing error vs recorded over {len(recorded_ms)} gaps: sent '
               f'{stats(sent_err)}; received {stats(arr_err)}; player: '
               f'{procs.log(player).strip().splitlines()[-1]}')
    print(summary)
    # Within 5 ms. On this shared 2-core machine (load average 3-5 from the other engineers'
    # work) any process can wait a few ms for a CPU, and one late message spoils two gaps: so
    # 95 % of the sent gaps within 5 ms, none over 30 ms, and the median, as received, within 2 ms.
    # Measured numbers: src/apf_bag/README.md.
    assert np.mean(sent_err <= 5.0) >= 0.95 and sent_err.max() < 30.0, summary
    assert np.median(arr_err) < 2.0, summary


def test_play_topics_remap_offset_rate_clock(procs, tmp_path: Path) -> None:
    bag, log = tmp_path / 'synthetic', tmp_path / 'probe.jsonl'
    written = synthetic_bag(bag, [0.0] + [50.0] * 29)  # 30 messages, 1.45 s; every 3rd is odom
    start_ns = written[0][1]
    kept = [(s, d) for t, s, d in written if t == '/apf/detections' and s - start_ns >= 500_000_000]
    want = [d for _, d in kept]
    probe = _probe(procs, log, ['/replayed:apf_msgs/msg/Detections',
                                '/apf/detections:apf_msgs/msg/Detections',
                                '/odom:nav_msgs/msg/Odometry',
                                '/clock:rosgraph_msgs/msg/Clock:best_effort'], 10_000)
    player = procs.start([*BAG, 'play', bag, '--topics', '/apf/detections', '--remap',
                          '/apf/detections:=/replayed', '--start-offset', '0.5', '--rate', '2',
                          '--clock', '50', '--wait-for-subscribers', '30', '--delay', '0.3'],
                         'player')
    assert player.wait(30) == 0, procs.dump()
    procs.wait_for(lambda: sum(m['topic'] == '/replayed' for m in jsonl(log)) >= len(want), 10,
                   'all replayed messages')
    procs.terminate(probe)
    got = jsonl(log)
    replayed = [m for m in got if m['topic'] == '/replayed']
    assert [bytes.fromhex(m['cdr']) for m in replayed] == want
    assert not [m for m in got if m['topic'] in ('/apf/detections', '/odom')]
    span_s = (replayed[-1]['t_ns'] - replayed[0]['t_ns']) / 1e9
    bag_span_s = (kept[-1][0] - kept[0][0]) / 1e9
    assert span_s == pytest.approx(bag_span_s / 2, abs=0.03), span_s
    clock_ns = []
    for m in got:
        if m['topic'] == '/clock':
            raw = bytes.fromhex(m['cdr'])  # CDR header (4 bytes), then int32 sec, uint32 nanosec
            sec, nsec = int.from_bytes(raw[4:8], 'little'), int.from_bytes(raw[8:12], 'little')
            clock_ns.append(sec * 10**9 + nsec)
    assert len(clock_ns) >= 8, f'{len(clock_ns)} /clock messages in ~0.47 s at 50 Hz'
    assert clock_ns == sorted(clock_ns)
    assert start_ns + 500_000_000 <= clock_ns[0] and clock_ns[-1] <= written[-1][1]


def test_play_loop_repeats_until_signalled(procs, tmp_path: Path) -> None:
    bag, log = tmp_path / 'synthetic', tmp_path / 'probe.jsonl'
    written = synthetic_bag(bag, [0.0] + [10.0] * 9, with_odom=False)
    probe = _probe(procs, log, ['/apf/detections:apf_msgs/msg/Detections'], 3 * len(written))
    player = procs.start([*BAG, 'play', bag, '--loop', '--wait-for-subscribers', '30'], 'player')
    assert probe.wait(60) == 0, procs.dump()
    assert procs.terminate(player) == 0, procs.dump()
    got = [bytes.fromhex(m['cdr']) for m in jsonl(log)]
    assert got == [d for _, _, d in written] * 3
