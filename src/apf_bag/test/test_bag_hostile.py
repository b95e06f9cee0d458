"""Damaged and hostile bags: always one line naming the file and what is wrong, never a traceback.

Property tests (hypothesis) cut, delete, insert and flip bytes of real-format MCAP and sqlite3
bags and feed garbage metadata.yaml; reading must either succeed or raise a :class:`BagError`
whose message is one line naming the file, and never allocate much more than the file's size.
"""
from __future__ import annotations

import shutil
import struct
import subprocess
import sys
import tracemalloc
from collections.abc import Callable
from pathlib import Path

import pytest
import yaml
import zstandard
from apf_bag.errors import BagError
from apf_bag.info import summarize
from apf_bag.reader import open_bag
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

sys.path.insert(0, str(Path(__file__).resolve().parent))

import rosbag2_formats as F  # noqa: N812

MAGIC = b'\x89MCAP0\r\n'
ALLOC_LIMIT = 32 << 20  # peak Python allocation while reading a ~100 kB bag [bytes]
SETTINGS = settings(max_examples=60, deadline=None,
                    suppress_health_check=[HealthCheck.function_scoped_fixture,
                                           HealthCheck.too_slow])


def read_everything(bag: Path) -> None:
    summarize(bag)
    with open_bag(bag) as b:
        for _ in b.messages():
            pass


def assert_clean_failure_or_success(bag: Path, name: str) -> None:
    tracemalloc.start()
    try:
        read_everything(bag)
    except BagError as exc:
        text = str(exc)
        assert '\n' not in text, text
        assert name in text, text
    finally:
        _, peak = tracemalloc.get_traced_memory()
        tracemalloc.stop()
    assert peak < ALLOC_LIMIT, f'reading allocated {peak} bytes'


@pytest.fixture(scope='module')
def pristine(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp('pristine')
    out = {}
    for storage in ('mcap', 'sqlite3'):
        (root / storage).mkdir()
        out[storage], _ = F.make_talker(root / storage, storage)
    zbag = root / 'zstd_small'
    zbag.mkdir()
    topics = F.talker_topics()
    F.write_mcap(zbag / 'z_0.mcap', topics, compression='zstd', chunk_size=256)
    F.write_metadata(zbag, F.metadata_doc(9, 'mcap', ['z_0.mcap'], topics))
    out['zstd_small'] = zbag
    return out


def mutated(pristine: Path, tmp: Path, change: Callable[[bytes], bytes]) -> tuple[Path, str]:
    bag = tmp / 'bag'
    if bag.exists():
        shutil.rmtree(bag)
    shutil.copytree(pristine, bag)
    data_file = next(p for p in bag.iterdir() if p.name != 'metadata.yaml')
    data_file.write_bytes(change(data_file.read_bytes()))
    return bag, data_file.name


@pytest.mark.parametrize('kind', ['mcap', 'sqlite3', 'zstd_small'])
@SETTINGS
@given(data=st.data())
def test_cut_deleted_inserted_or_flipped_bytes(pristine: dict[str, Path], tmp_path: Path,
                                               kind: str, data: st.DataObject) -> None:
    size = (next(p for p in pristine[kind].iterdir() if p.name != 'metadata.yaml')).stat().st_size
    op = data.draw(st.sampled_from(['cut', 'delete', 'insert', 'flip']))
    at = data.draw(st.integers(0, size - 1))
    if op == 'cut':
        change = lambda b: b[:at]  # noqa: E731
    elif op == 'delete':
        n = data.draw(st.integers(1, 64))
        change = lambda b: b[:at] + b[at + n:]  # noqa: E731
    elif op == 'insert':
        junk = data.draw(st.binary(min_size=1, max_size=32))
        change = lambda b: b[:at] + junk + b[at:]  # noqa: E731
    else:
        flips = data.draw(st.lists(st.tuples(st.integers(0, size - 1), st.integers(1, 255)),
                                   min_size=1, max_size=4))

        def change(b: bytes) -> bytes:
            buf = bytearray(b)
            for pos, x in flips:
                buf[pos] ^= x
            return bytes(buf)
    bag, name = mutated(pristine[kind], tmp_path, change)
    assert_clean_failure_or_success(bag, name)


def test_ten_deleted_bytes_and_flipped_zstd_bytes_are_one_line(pristine: dict[str, Path],
                                                               tmp_path: Path) -> None:
    # The two reports of issue 18: MemoryError from info/play, ZstdError from play.
    src = next(p for p in pristine['zstd_small'].iterdir() if p.suffix == '.mcap')
    raw = src.read_bytes()
    for k, change in enumerate([lambda b: b[:400] + b[410:],
                                lambda b: b[:300] + bytes([b[300] ^ 0x5A, b[301] ^ 0xA5])
                                + b[302:]]):
        bag, name = mutated(pristine['zstd_small'], tmp_path / str(k), change)
        assert raw != (bag / name).read_bytes()
        for verb in ('info', 'play'):
            proc = subprocess.run([sys.executable, '-m', 'apf_bag', verb, str(bag), '--rate', '0']
                                  if verb == 'play' else
                                  [sys.executable, '-m', 'apf_bag', verb, str(bag)],
                                  capture_output=True, text=True, timeout=60, check=False)
            if verb == 'info' and proc.returncode == 0:
                continue  # a flipped byte inside chunk data is only seen when it is read
            assert proc.returncode == 1, proc
            assert 'Traceback' not in proc.stderr, proc.stderr
            lines = [ln for ln in proc.stderr.splitlines() if 'error' in ln]
            assert len(lines) == 1 and name in lines[0], proc.stderr


def _record(op: int, body: bytes) -> bytes:
    return struct.pack('<BQ', op, len(body)) + body


def _string(s: str) -> bytes:
    return struct.pack('<I', len(s)) + s.encode()


def _mcap(records: bytes) -> bytes:
    header = _record(0x01, _string('ros2') + _string('hand'))
    data_end = _record(0x0F, struct.pack('<I', 0))
    footer = _record(0x02, struct.pack('<QQI', 0, 0, 0))
    return MAGIC + header + records + data_end + footer + MAGIC


@pytest.mark.parametrize('records', [
    # a record that claims 2**63 bytes
    struct.pack('<BQ', 0x03, 2**63) + b'\x00' * 16,
    # a schema whose name claims 4 GiB
    _record(0x03, struct.pack('<H', 1) + struct.pack('<I', 2**32 - 1) + b'abc'),
    # a chunk that claims 1 TiB uncompressed
    _record(0x06, struct.pack('<QQQI', 0, 1, 2**40, 0) + _string('zstd') + struct.pack('<Q', 4)
            + b'\x28\xb5\x2f\xfd'),
    # a zstd chunk whose frame claims more than its header says
    _record(0x06, struct.pack('<QQQI', 0, 1, 10, 0) + _string('zstd')
            + struct.pack('<Q', 17) + zstandard.ZstdCompressor().compress(b'x' * 1000)[:17]),
    # a message on a channel nobody defined
    _record(0x05, struct.pack('<HIQQ', 7, 0, 5, 5) + b'\x00\x01\x00\x00'),
    # an unknown reserved opcode
    _record(0x42, b'\x00' * 8),
])
def test_huge_declared_lengths_are_refused(tmp_path: Path, records: bytes) -> None:
    path = tmp_path / 'hostile.mcap'
    path.write_bytes(_mcap(records))
    tracemalloc.start()
    try:
        with pytest.raises(BagError, match=r'hostile\.mcap'):
            read_everything(path)
    finally:
        _, peak = tracemalloc.get_traced_memory()
        tracemalloc.stop()
    assert peak < ALLOC_LIMIT


@pytest.mark.parametrize('text', [
    b'\x00\x01binary\xff',  # binary
    b'rosbag2_bagfile_information: [1, 2',  # not YAML
    b'a: &x [1]\nb: *x\n',  # alias
    b'rosbag2_bagfile_information:\n  version: 4\n',  # fields missing
    b'[' * 5000,  # deep nesting
    b'\xff\xfe\x00m\x00e\x00t\x00a',  # UTF-16
])
def test_garbage_metadata_is_one_line(pristine: dict[str, Path], tmp_path: Path,
                                      text: bytes) -> None:
    bag = tmp_path / 'bag'
    shutil.copytree(pristine['mcap'], bag)
    (bag / 'metadata.yaml').write_bytes(text)
    with pytest.raises(BagError) as info:
        read_everything(bag)
    assert 'metadata.yaml' in str(info.value) and '\n' not in str(info.value)


@SETTINGS
@given(value=st.one_of(st.integers(-2**70, 2**70), st.text(max_size=20), st.none(),
                       st.lists(st.integers(), max_size=3), st.floats(allow_nan=True)),
       key=st.sampled_from(['version', 'message_count', 'storage_identifier',
                            'relative_file_paths', 'topics_with_message_count', 'duration',
                            'compression_mode', 'files', 'custom_data']))
def test_any_wrong_metadata_field_is_one_line_or_accepted(pristine: dict[str, Path],
                                                          tmp_path: Path, value: object,
                                                          key: str) -> None:
    bag = tmp_path / 'bag'
    if bag.exists():
        shutil.rmtree(bag)
    shutil.copytree(pristine['mcap'], bag)
    doc = yaml.safe_load((bag / 'metadata.yaml').read_text())
    doc['rosbag2_bagfile_information'][key] = value
    (bag / 'metadata.yaml').write_text(yaml.safe_dump(doc))
    assert_clean_failure_or_success(bag, 'bag')
