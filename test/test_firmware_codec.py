"""The firmware's C codec (firmware/protocol.c) against the shared vectors and the Python codec.

A small C program (firmware/test/codec_cli.c), compiled here with the host's C compiler, encodes
and decodes on request; every vector of test/vectors/protocol_vectors.json must come out the same
as from apf_base_driver/protocol.py, and so must seeded random streams of frames, garbage,
bit flips and truncations.
"""
from __future__ import annotations

import dataclasses
import json
import random
import shutil
import subprocess
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest
from apf_common.processes import ProcessGroup
from procs import missing

from apf_base_driver import protocol as p

REPO = Path(__file__).resolve().parents[1]
FIRMWARE = REPO / 'src' / 'apf_base_driver' / 'firmware'
VECTORS = json.loads(
    (REPO / 'src' / 'apf_base_driver' / 'test' / 'vectors' / 'protocol_vectors.json').read_text())


REPLY_S = 30.0  # bound for codec_cli (built with the sanitizers) to answer one request [s]


class CodecCli:
    """The compiled codec_cli, one line in, one line out (a harness coprocess)."""

    def __init__(self, group: ProcessGroup, exe: Path) -> None:
        self.proc = group.start_coprocess([exe], 'codec_cli')

    def ask(self, line: str) -> str:
        return self.proc.request(line, REPLY_S).strip()

    def encode(self, msg: p.Message, seq: int) -> bytes:
        out = self.ask(f'encode {int(msg.TYPE)} {seq} ' + ' '.join(map(str, flatten(msg))))
        assert out.startswith('frame '), out
        return bytes.fromhex(out[6:])

    def decode(self, data: bytes) -> tuple[list[tuple[int, int, list[int]]], int]:
        """(type, seq, fields) of each frame found, and the CRC error count."""
        out = self.ask(f'decode {data.hex()}')
        *frames, end = out.split('|')
        assert end.startswith('end '), out
        parsed = []
        for f in frames:
            words = f.split()
            assert words[0] == 'frame', out
            parsed.append((int(words[1]), int(words[2]), [int(w) for w in words[3:]]))
        return parsed, int(end[4:])

    def timed(self, chunks: list[tuple[int, bytes]],
              end_ms: int) -> tuple[list[tuple[int, int, list[int]]], int, int]:
        """Chunks fed at their times [ms] with the inter-byte timeout: frames, CRC errors,
        timeouts."""
        out = self.ask(f'timed {end_ms} ' + ' '.join(f'{t} {d.hex() or "-"}' for t, d in chunks))
        *frames, end = out.split('|')
        assert end.startswith('end '), out
        parsed = []
        for f in frames:
            words = f.split()
            parsed.append((int(words[1]), int(words[2]), [int(w) for w in words[3:]]))
        crc, timeouts = (int(w) for w in end.split()[1:3])
        return parsed, crc, timeouts

    def close(self) -> None:
        assert self.proc.close(5.0) == 0, self.proc.output()


def flatten(msg: p.Message) -> list[int]:
    values: list[int] = []
    for f in dataclasses.fields(msg):
        v = getattr(msg, f.name)
        values.extend(v if isinstance(v, tuple) else [v])
    return values


def vector_msg(v: dict[str, Any]) -> p.Message:
    return p.message_from_fields(p.MsgType[v['type']], v['fields'])


@pytest.fixture(scope='module')
def cli(tmp_path_factory: pytest.TempPathFactory) -> Iterator[CodecCli]:
    cc = shutil.which('cc') or shutil.which('gcc')
    if cc is None:
        missing('no host C compiler (cc/gcc): install gcc to test the firmware codec')
    exe = tmp_path_factory.mktemp('codec') / 'codec_cli'
    subprocess.run([cc, '-std=c99', '-O1', '-Wall', '-Wextra', '-Werror', '-pedantic',
                    '-fsanitize=address,undefined', '-fno-sanitize-recover=all', '-o', str(exe),
                    str(FIRMWARE / 'test' / 'codec_cli.c'), str(FIRMWARE / 'protocol.c')],
                   check=True)
    with ProcessGroup(log_dir=exe.parent) as group:  # its stderr (sanitizers): codec_cli.log
        c = CodecCli(group, exe)
        yield c
        c.close()


def test_crc_check_value(cli: CodecCli) -> None:
    check = VECTORS['crc_check']
    assert int(cli.ask('crc ' + check['input_ascii'].encode().hex()), 16) == \
        int(check['crc16_ccitt_false'], 16)


@pytest.mark.parametrize('vec', VECTORS['frames'], ids=lambda v: v['name'])
def test_frame_vector_encodes_and_decodes(cli: CodecCli, vec: dict[str, Any]) -> None:
    msg = vector_msg(vec)
    assert cli.encode(msg, vec['seq']).hex() == vec['hex']
    frames, crc_errors = cli.decode(bytes.fromhex(vec['hex']))
    assert frames == [(int(msg.TYPE), vec['seq'], flatten(msg))]
    assert crc_errors == 0


@pytest.mark.parametrize('vec', VECTORS['streams'], ids=lambda v: v['name'])
def test_stream_vector(cli: CodecCli, vec: dict[str, Any]) -> None:
    frames, crc_errors = cli.decode(bytes.fromhex(vec['hex']))
    want = [(int(vector_msg(e).TYPE), e['seq'], flatten(vector_msg(e))) for e in vec['expect']]
    assert frames == want
    assert crc_errors == vec['crc_errors']


@pytest.mark.parametrize('vec', VECTORS['timed_streams'], ids=lambda v: v['name'])
def test_timed_stream_vector(cli: CodecCli, vec: dict[str, Any]) -> None:
    """The inter-byte timeout (a cut frame does not hide the ESTOP behind it) in C."""
    assert VECTORS['interbyte_timeout_ms'] == round(p.MCU_INTERBYTE_TIMEOUT_S * 1000)
    chunks = [(c['t_ms'], bytes.fromhex(c['hex'])) for c in vec['chunks']]
    frames, crc_errors, timeouts = cli.timed(chunks, vec['end_ms'])
    want = [(int(vector_msg(e).TYPE), e['seq'], flatten(vector_msg(e))) for e in vec['expect']]
    assert (frames, crc_errors, timeouts) == (want, vec['crc_errors'], vec['timeouts'])


def random_msg(rng: random.Random) -> p.Message:
    i32 = lambda: rng.choice([0, 1, -1, 2**31 - 1, -2**31, rng.randint(-2**31, 2**31 - 1)])  # noqa: E731
    u8 = lambda: rng.randrange(256)  # noqa: E731
    makers: list[Callable[[], p.Message]] = [
        p.Hello, p.Heartbeat, p.Estop, p.ClearEstop, p.GetStatus,
        lambda: p.SetRates((i32(), i32(), i32(), i32())),
        lambda: p.Enable(u8()),
        lambda: p.HelloReply(u8(), u8(), rng.randrange(2**32), rng.randrange(2**32),
                             rng.randrange(2**16)),
        lambda: p.Status((i32(), i32(), i32(), i32()), (i32(), i32(), i32(), i32()), u8(),
                         rng.randrange(2**16), u8(), rng.randrange(2**32)),
        lambda: p.Ack(u8(), u8()),
        lambda: p.Nak(u8(), u8(), u8()),
    ]
    msg: p.Message = rng.choice(makers)()
    return msg


def random_stream(rng: random.Random) -> bytes:
    out = bytearray()
    for _ in range(rng.randint(1, 8)):
        frame = bytearray(p.encode(random_msg(rng), rng.randrange(256)))
        kind = rng.random()
        if kind < 0.15:
            frame[rng.randrange(len(frame))] ^= 1 << rng.randrange(8)  # bit flip
        elif kind < 0.25:
            frame = frame[:rng.randrange(1, len(frame))]  # truncated
        out += frame
        if rng.random() < 0.3:  # garbage, rich in start bytes
            out += bytes(rng.choice([0xA5, rng.randrange(256)]) for _ in range(rng.randint(1, 12)))
    return bytes(out)


def test_random_streams_decode_like_python(cli: CodecCli) -> None:
    rng = random.Random(20261213)
    for _ in range(400):
        data = random_stream(rng)
        dec = p.Decoder()
        want = [(int(f.msg.TYPE), f.seq, flatten(f.msg)) for f in dec.feed(data)]
        frames, crc_errors = cli.decode(data)
        assert (frames, crc_errors) == (want, dec.crc_errors), data.hex()


def python_timed(chunks: list[tuple[int, bytes]],
                 end_ms: int) -> tuple[list[tuple[int, int, list[int]]], int, int]:
    dec = p.Decoder(p.MCU_INTERBYTE_TIMEOUT_S)
    frames: list[p.Frame] = []
    for t, data in chunks:
        frames += dec.expire(t / 1000.0)
        frames += dec.feed(data, t / 1000.0)
    frames += dec.expire(end_ms / 1000.0)
    return ([(int(f.msg.TYPE), f.seq, flatten(f.msg)) for f in frames], dec.crc_errors,
            dec.timeouts)


def test_random_timed_streams_decode_like_python(cli: CodecCli) -> None:
    """Random streams cut into chunks with random gaps around the timeout: C == Python."""
    rng = random.Random(20261214)
    timeouts = 0
    for _ in range(300):
        data = random_stream(rng)
        chunks, t, i = [], 0, 0
        while i < len(data):
            n = rng.randint(1, 30)
            chunks.append((t, data[i:i + n]))
            i += n
            t += rng.choice([0, 1, 9, 10, 11, 50])
        end_ms = t + rng.choice([0, 9, 10, 100])
        want = python_timed(chunks, end_ms)
        assert cli.timed(chunks, end_ms) == want, (chunks, end_ms)
        timeouts += want[2]
    assert timeouts > 50  # the timeout was exercised


def test_random_messages_encode_like_python(cli: CodecCli) -> None:
    rng = random.Random(7)
    for _ in range(300):
        msg, seq = random_msg(rng), rng.randrange(256)
        assert cli.encode(msg, seq) == p.encode(msg, seq), msg


def test_controller_behaviour_host_unit_tests(tmp_path: Path) -> None:
    """firmware/controller.c (replies, ramps, watchdog, clamping, ESTOP) with a fake HAL."""
    cc = shutil.which('cc') or shutil.which('gcc')
    if cc is None:
        missing('no host C compiler (cc/gcc): install gcc to test the firmware controller')
    exe = tmp_path / 'controller_test'
    subprocess.run([cc, '-std=c99', '-O1', '-Wall', '-Wextra', '-Werror', '-pedantic',
                    '-fsanitize=address,undefined', '-fno-sanitize-recover=all', '-o', str(exe),
                    str(FIRMWARE / 'test' / 'controller_test.c'),
                    str(FIRMWARE / 'controller.c'), str(FIRMWARE / 'protocol.c')], check=True)
    res = subprocess.run([str(exe)], capture_output=True, text=True, check=False)
    assert res.returncode == 0, res.stdout + res.stderr
    passed, failed = (int(w) for w in res.stdout.split()[::2][:2])
    assert failed == 0 and passed >= 40, res.stdout
