"""``apf_bag play`` of bags laid out as the real ``ros2 bag record`` writes them, over real DDS.

The bags come from ``src/apf_bag/test/rosbag2_formats.py`` (rosbag2's own format definitions and
test resources, not apf_bag's writer); player and subscriber are separate processes on this
test's domain. Every message must arrive, in order, with its recorded bytes.
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SCRIPTS = Path(__file__).resolve().parent / 'scripts'
sys.path.insert(0, str(REPO / 'src' / 'apf_bag' / 'test'))

import rosbag2_formats as F  # noqa: E402, N812

BAG = [sys.executable, '-m', 'apf_bag']


def arrivals(log: Path) -> list[tuple[str, str]]:
    return [(d['topic'], d['cdr']) for d in
            (json.loads(ln) for ln in log.read_text().splitlines() if ln.endswith('}'))]


def same_cdr(got: list[str], want: list[str]) -> bool:
    """Equal payloads; the wire may pad a payload with up to 3 zero bytes to 4-byte alignment."""
    return len(got) == len(want) and all(
        g.startswith(w) and len(g) - len(w) <= 6 and set(g[len(w):]) <= {'0'}
        for g, w in zip(got, want, strict=True))


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_talker_bag_at_recorded_speed(procs, tmp_path: Path, storage: str) -> None:
    # rosbag2_py's talker bag (Foxy, metadata version 4), its storage recording no QoS: before
    # apf_bag this played 0 messages and exited 0.
    bag, topics = F.make_talker(tmp_path, storage, 'storage-without-qos')
    want = [(name, d.hex()) for _, name, d in F.in_time_order(topics)]
    log = tmp_path / 'probe.jsonl'
    # /rosout is played elsewhere: every node, the player too, logs to the real one.
    probe = procs.start([sys.executable, SCRIPTS / 'bag_probe.py', log,
                         '/topic:std_msgs/msg/String', '/bag/rosout:rcl_interfaces/msg/Log',
                         '--count', str(len(want)), '--timeout', '60'], 'probe')
    procs.wait_for(lambda: 'ready' in procs.log(probe), 30, 'the probe')
    player = procs.start([*BAG, 'play', bag, '--remap', '/rosout:=/bag/rosout',
                          '--wait-for-subscribers', '20', '--delay', '0.3'], 'player')
    assert player.wait(60) == 0, procs.dump()
    assert probe.wait(30) == 0, procs.dump()
    assert len(want) == 20
    got = arrivals(log)
    for topic, played in (('/topic', '/topic'), ('/rosout', '/bag/rosout')):
        assert same_cdr([c for t, c in got if t == played], [c for t, c in want if t == topic])
    assert 'played 20 messages' in procs.log(player)


def test_split_bag_topic_selection_as_fast_as_possible(procs, tmp_path: Path) -> None:
    # rosbag2_py's wbag: five MCAP files, relative names; `--rate 0 --topics AAA` plays 804.
    bag, topics = F.make_wbag(tmp_path)
    want = [d.hex() for _, name, d in F.in_time_order(topics) if name == 'AAA']
    log = tmp_path / 'probe.jsonl'
    probe = procs.start([sys.executable, SCRIPTS / 'bag_probe.py', log,
                         '/AAA:std_msgs/msg/String', '--count', str(len(want)),
                         '--timeout', '60'], 'probe')
    procs.wait_for(lambda: 'ready' in procs.log(probe), 30, 'the probe')
    player = procs.start([*BAG, 'play', bag, '--rate', '0', '--topics', 'AAA',
                          '--wait-for-subscribers', '20', '--delay', '0.3'], 'player')
    assert player.wait(60) == 0, procs.dump()
    assert probe.wait(30) == 0, procs.dump()
    assert same_cdr([c for _, c in arrivals(log)], want) and len(want) == 804
