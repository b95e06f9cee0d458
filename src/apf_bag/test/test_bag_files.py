"""Bag files without a ROS graph: writing (split, custom types), old formats, info, errors."""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from ament_index_python.packages import get_package_share_directory
from apf_bag.__main__ import main
from apf_bag.core import NS_PER_S, SplitPolicy, subscription_qos
from apf_bag.errors import UnknownTypeError
from apf_bag.info import summarize
from apf_bag.reader import open_bag
from apf_bag.typedefs import TypeRegistry
from apf_bag.writer import SplitBagWriter
from rclpy.serialization import deserialize_message, serialize_message
from rosbags.interfaces import MessageDefinitionFormat
from rosbags.rosbag2 import Reader, StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

from apf_msgs.msg import DetectedObject, Detections


def detections(i: int) -> bytes:
    msg = Detections()
    msg.header.frame_id = 'base_link'
    msg.header.stamp.sec = i
    obj = DetectedObject(kind=DetectedObject.TARGET, radius=0.05, confidence=0.9)
    obj.position.x, obj.position.y = 2.0 + i, -0.5
    msg.objects.append(obj)
    return bytes(serialize_message(msg))


def write_bag(out: Path, storage: str, n: int, split: SplitPolicy | None = None,
              period_ns: int = 10_000_000) -> list[tuple[str, int, bytes]]:
    """Write ``n`` Detections and ``n`` String messages; returns what was written."""
    ts = get_typestore(Stores.ROS2_JAZZY)
    string = ts.types['std_msgs/msg/String']
    w = SplitBagWriter(out, storage, split)
    w.add_topic('/apf/detections', 'apf_msgs/msg/Detections', [subscription_qos([])])
    w.add_topic('/chatter', 'std_msgs/msg/String', [])
    written = []
    for i in range(n):
        for topic, data in (('/apf/detections', detections(i)),
                            ('/chatter', bytes(ts.serialize_cdr(string(data=f'hello {i}'),
                                                                'std_msgs/msg/String')))):
            stamp = NS_PER_S + i * period_ns
            w.write(topic, stamp, data)
            written.append((topic, stamp, data))
    w.close()
    return written


def read_bag(path: Path) -> list[tuple[str, int, bytes]]:
    with Reader(path) as r:
        return [(c.topic, t, bytes(d)) for c, t, d in r.messages()]


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_round_trip_with_custom_type(tmp_path: Path, storage: str) -> None:
    bag = tmp_path / 'run'
    written = write_bag(bag, storage, 20)
    assert read_bag(bag) == written
    ext = {'mcap': 'mcap', 'sqlite3': 'db3'}[storage]
    assert sorted(p.name for p in bag.iterdir()) == ['metadata.yaml', f'run_0.{ext}']
    # The bytes are real apf_msgs/Detections for rclpy (what ros2 bag play would hand DDS).
    msg = deserialize_message(read_bag(bag)[2][2], Detections)
    assert msg.objects[0].position.x == 3.0 and msg.header.stamp.sec == 1


def test_metadata_and_schema_describe_the_custom_type(tmp_path: Path) -> None:
    bag = tmp_path / 'run'
    write_bag(bag, 'mcap', 2)
    info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert info['version'] == 9 and info['storage_identifier'] == 'mcap'
    topic = next(t['topic_metadata'] for t in info['topics_with_message_count']
                 if t['topic_metadata']['name'] == '/apf/detections')
    installed = json.loads((Path(get_package_share_directory('apf_msgs'))
                            / 'msg' / 'Detections.json').read_text())
    want = next(h['hash_string'] for h in installed['type_hashes']
                if h['type_name'] == 'apf_msgs/msg/Detections')
    assert topic['type_description_hash'] == want
    assert topic['offered_qos_profiles'][0]['reliability'] == 'best_effort'
    with Reader(bag) as r:  # MCAP schema: the full ros2msg text, nested types included
        conn = next(c for c in r.connections if c.topic == '/apf/detections')
        assert conn.msgdef.format == MessageDefinitionFormat.MSG
        assert 'MSG: apf_msgs/DetectedObject' in conn.msgdef.data
        assert 'geometry_msgs/Point pixel' in conn.msgdef.data


def test_foxglove_decodes_every_message_we_write(tmp_path: Path) -> None:
    # Foxglove's reference reader and its ROS 2 decoder, from the schema text alone (no ROS).
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    bag = tmp_path / 'run'
    written = write_bag(bag, 'mcap', 12)
    with (bag / 'run_0.mcap').open('rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        decoded = [(c.topic, m.log_time, d) for _, c, m, d in reader.iter_decoded_messages()]
        assert reader.get_header().profile == 'ros2'
    assert [(t, s) for t, s, _ in decoded] == [(t, s) for t, s, _ in written]
    dets = [d for t, _, d in decoded if t == '/apf/detections']
    assert [round(d.objects[0].position.x, 6) for d in dets] == [2.0 + i for i in range(12)]
    assert [d.data for t, _, d in decoded if t == '/chatter'] == [f'hello {i}' for i in range(12)]


def test_split_by_size_lists_every_file_in_order(tmp_path: Path) -> None:
    bag = tmp_path / 'big'
    written = write_bag(bag, 'mcap', 200, SplitPolicy(max_bytes=4000))
    info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    files = info['relative_file_paths']
    assert len(files) >= 3 and files[:2] == ['big_0.mcap', 'big_1.mcap']
    assert all((bag / f).is_file() for f in files)
    assert sum(f['message_count'] for f in info['files']) == 400 == info['message_count']
    assert read_bag(bag) == written


def test_split_by_duration(tmp_path: Path) -> None:
    bag = tmp_path / 'long'
    # 100 rounds 50 ms apart = 4.95 s of messages, split every 1 s -> 5 files
    written = write_bag(bag, 'sqlite3', 100, SplitPolicy(max_duration_ns=NS_PER_S),
                        period_ns=50_000_000)
    info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert len(info['relative_file_paths']) == 5
    assert read_bag(bag) == written


def test_output_directory_must_be_new(tmp_path: Path) -> None:
    with pytest.raises(Exception, match='exists already'):
        SplitBagWriter(tmp_path, 'mcap')


def test_registry_reads_installed_msg_files_and_rejects_unknown_types() -> None:
    reg = TypeRegistry()
    assert not reg.has('apf_msgs/msg/StepperState')
    assert reg.ensure('apf_msgs/StepperState') == 'apf_msgs/msg/StepperState'
    assert reg.warnings == []  # hashes agree with colcon's type descriptions
    with pytest.raises(UnknownTypeError, match='package no_such_msgs is not installed'):
        reg.ensure('no_such_msgs/msg/Thing')
    with pytest.raises(UnknownTypeError, match=r'has no msg/Nope\.msg'):
        reg.ensure('apf_msgs/msg/Nope')


def _rosbags_bag(path: Path, version: int, storage: StoragePlugin) -> None:
    ts = get_typestore(Stores.ROS2_JAZZY)
    twist, v3 = ts.types['geometry_msgs/msg/Twist'], ts.types['geometry_msgs/msg/Vector3']
    with Writer(path, version=version, storage_plugin=storage) as w:  # type: ignore[arg-type]
        c = w.add_connection('/cmd_vel', 'geometry_msgs/msg/Twist', typestore=ts)
        for i in range(5):
            m = twist(linear=v3(x=0.1 * i, y=0.0, z=0.0), angular=v3(x=0.0, y=0.0, z=0.0))
            w.write(c, NS_PER_S + i * 100_000_000, ts.serialize_cdr(m, 'geometry_msgs/msg/Twist'))


@pytest.mark.parametrize('version', [5, 8, 9])
@pytest.mark.parametrize('storage', [StoragePlugin.MCAP, StoragePlugin.SQLITE3])
def test_info_reads_older_metadata_versions(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                            version: int, storage: StoragePlugin) -> None:
    bag = tmp_path / 'old'
    _rosbags_bag(bag, 8 if version < 9 else 9, storage)
    if version == 5:  # Humble-era metadata: no hash, no ros_distro, QoS as a YAML string
        meta = yaml.safe_load((bag / 'metadata.yaml').read_text())
        info = meta['rosbag2_bagfile_information']
        info['version'] = 5
        info.pop('ros_distro')
        for t in info['topics_with_message_count']:
            t['topic_metadata'].pop('type_description_hash')
        (bag / 'metadata.yaml').write_text(yaml.safe_dump(meta))
    assert main(['info', str(bag)]) == 0
    out = capsys.readouterr().out
    assert 'Topic: /cmd_vel | Type: geometry_msgs/msg/Twist | Count: 5' in out
    assert 'Duration:          0.400s' in out
    s = summarize(bag)
    assert s.message_count == 5 and s.storage == ('mcap' if storage == StoragePlugin.MCAP
                                                  else 'sqlite3')


def _cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, '-m', 'apf_bag', *args],
                          capture_output=True, text=True, timeout=60, env=dict(os.environ),
                          check=False)


def _assert_one_line_error(proc: subprocess.CompletedProcess[str], *needles: str) -> None:
    assert proc.returncode == 1, proc
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert 'Traceback' not in proc.stderr
    for needle in needles:
        assert needle in lines[0], lines[0]


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_missing_metadata_is_rebuilt_from_the_storage_files(tmp_path: Path, storage: str) -> None:
    # As `ros2 bag reindex` would: the split files' own indexes give topics and counts.
    bag = tmp_path / 'run'
    written = write_bag(bag, storage, 60, SplitPolicy(max_bytes=1500))
    full = summarize(bag)
    (bag / 'metadata.yaml').unlink()
    rebuilt = summarize(bag)
    assert len(rebuilt.files) > 1 and rebuilt.files == full.files
    assert (rebuilt.message_count, rebuilt.start_ns, rebuilt.duration_ns) == (
        full.message_count, full.start_ns, full.duration_ns)
    assert [(t.name, t.msgtype, t.count) for t in rebuilt.topics] == [
        (t.name, t.msgtype, t.count) for t in full.topics]
    assert not rebuilt.from_metadata_file
    with open_bag(bag) as b:
        assert list(b.messages()) == sorted(written, key=lambda m: m[1])
    (bag / 'notes.txt').write_text('x')
    for f in bag.glob('run_*'):
        f.unlink()
    _assert_one_line_error(_cli('info', str(bag)), 'has no metadata.yaml', 'not a bag directory')


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_truncated_file_is_one_clear_line(tmp_path: Path, storage: str) -> None:
    bag = tmp_path / 'run'
    write_bag(bag, storage, 400)
    data = next(p for p in bag.iterdir() if p.suffix in ('.mcap', '.db3'))
    os.truncate(data, data.stat().st_size // 2)
    for verb in ('info', 'play'):
        _assert_one_line_error(_cli(verb, str(bag)), 'truncated or corrupt', str(bag))


def test_unknown_type_is_one_clear_line(tmp_path: Path) -> None:
    bag = tmp_path / 'alien'
    with Writer(bag, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        c = w.add_connection('/alien', 'alien_msgs/msg/Probe', msgdef='int32 x',
                             rihs01='RIHS01_' + '0' * 64)
        w.write(c, NS_PER_S, b'\x00\x01\x00\x00\x07\x00\x00\x00')
    info = _cli('info', str(bag))
    assert info.returncode == 0 and 'alien_msgs/msg/Probe' in info.stdout  # info still works
    _assert_one_line_error(_cli('play', str(bag)), 'alien_msgs/msg/Probe', '/alien')


def test_bad_arguments_are_one_clear_line(tmp_path: Path) -> None:
    bag = tmp_path / 'run'
    write_bag(bag, 'mcap', 2)
    _assert_one_line_error(_cli('play', str(bag), '--remap', '/a=/b'), 'bad remap')
    _assert_one_line_error(_cli('play', str(bag), '--topics', '/nope'), 'has no topic /nope')
    _assert_one_line_error(_cli('info', str(tmp_path / 'absent')), 'does not exist')
    _assert_one_line_error(_cli('record', '-o', str(tmp_path / 'x')), 'nothing to record')
    bad = tmp_path / 'qos.yaml'
    bad.write_text('/odom: {reliability: maybe}\n')
    _assert_one_line_error(_cli('play', str(bag), '--qos-profile-overrides-path', str(bad)),
                           str(bad), '/odom: reliability must be one of')
