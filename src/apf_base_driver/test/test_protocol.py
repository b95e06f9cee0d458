"""The protocol codec against the shared test vectors, plus property tests (hypothesis)."""
from __future__ import annotations

import json
import struct
from pathlib import Path
from typing import Any

import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from apf_base_driver import protocol as p

VECTORS = json.loads((Path(__file__).parent / 'vectors' / 'protocol_vectors.json').read_text())

INT32 = st.integers(-(2**31), 2**31 - 1)
U8 = st.integers(0, 255)


def test_crc_catalogue_check_value() -> None:
    assert p.crc16_ccitt_false(b'123456789') == 0x29B1
    assert p.crc16(b'123456789') == 0x29B1
    assert VECTORS['crc_check']['crc16_ccitt_false'] == '0x29b1'


@given(st.binary(max_size=80))
def test_table_crc_equals_bitwise_crc(data: bytes) -> None:
    assert p.crc16(data) == p.crc16_ccitt_false(data)


def test_doc_example_laid_by_hand() -> None:
    # PROTOCOL.md: SET_RATES seq 7, rates (1000, -1000, 0, 250), bytes laid out independently of
    # the codec, so the vectors file cannot drift with a codec bug.
    body = bytes([0x10, 0x07, 0x02]) + struct.pack('<4i', 1000, -1000, 0, 250)
    want = bytes([0xA5]) + body + p.crc16_ccitt_false(body).to_bytes(2, 'little')
    assert want.hex().startswith('a5100702e803000018fcffff00000000fa000000')
    entry = next(f for f in VECTORS['frames'] if f['name'] == 'set_rates_doc_example')
    assert entry['hex'] == want.hex()
    hello = next(f for f in VECTORS['frames'] if f['name'] == 'hello')
    assert hello['hex'] == 'a50000' + '01' + p.crc16_ccitt_false(b'\x00\x00\x01').to_bytes(
        2, 'little').hex()


def test_every_message_type_has_a_vector() -> None:
    assert {f['type'] for f in VECTORS['frames']} == {t.name for t in p.MsgType}


@pytest.mark.parametrize('vec', VECTORS['frames'], ids=lambda v: v['name'])
def test_frame_vectors(vec: dict[str, Any]) -> None:
    msg_type = p.MsgType[vec['type']]
    msg = p.message_from_fields(msg_type, vec['fields'])
    raw = bytes.fromhex(vec['hex'])
    assert p.encode(msg, vec['seq']) == raw
    assert len(raw) == p.PAYLOAD_SIZE[msg_type] + p.OVERHEAD
    frame = p.decode_frame(raw)
    assert frame == p.Frame(vec['seq'], msg)
    assert p.message_fields(frame.msg) == vec['fields']


@pytest.mark.parametrize('vec', VECTORS['streams'], ids=lambda v: v['name'])
@pytest.mark.parametrize('chunk', [1, 3, 1000])
def test_stream_vectors(vec: dict[str, Any], chunk: int) -> None:
    data = bytes.fromhex(vec['hex'])
    dec = p.Decoder()
    got = [f for i in range(0, len(data), chunk) for f in dec.feed(data[i:i + chunk])]
    want = [p.Frame(e['seq'], p.message_from_fields(p.MsgType[e['type']], e['fields']))
            for e in vec['expect']]
    assert got == want
    assert dec.crc_errors == vec['crc_errors']


def test_payload_sizes_match_protocol_md() -> None:
    sizes = {'HELLO': 0, 'SET_RATES': 16, 'HEARTBEAT': 0, 'ESTOP': 0, 'CLEAR_ESTOP': 0,
             'ENABLE': 1, 'GET_STATUS': 0, 'HELLO_REPLY': 12, 'STATUS': 40, 'ACK': 2, 'NAK': 3}
    assert {t.name: p.PAYLOAD_SIZE[t] for t in p.MsgType} == sizes


def test_encode_rejects_out_of_range() -> None:
    with pytest.raises(p.ProtocolError, match='cannot encode'):
        p.encode(p.SetRates((2**31, 0, 0, 0)), 0)
    with pytest.raises(p.ProtocolError, match='sequence number'):
        p.encode(p.Hello(), 256)
    with pytest.raises(p.ProtocolError, match='needs 4 values'):
        p.encode(p.SetRates((1, 2, 3)), 0)  # type: ignore[arg-type]


def test_decode_frame_errors_say_what() -> None:
    raw = bytearray(p.encode(p.Heartbeat(), 3))
    raw[-1] ^= 0xFF
    with pytest.raises(p.ProtocolError, match='CRC mismatch'):
        p.decode_frame(bytes(raw))
    with pytest.raises(p.ProtocolError, match='unknown message type'):
        p.decode_payload(0x55, b'')


def messages() -> st.SearchStrategy[p.Message]:
    rates = st.tuples(INT32, INT32, INT32, INT32)
    u32 = st.integers(0, 2**32 - 1)
    return st.one_of(
        st.just(p.Hello()), st.just(p.Heartbeat()), st.just(p.Estop()), st.just(p.ClearEstop()),
        st.just(p.GetStatus()),
        st.builds(p.SetRates, rates),
        st.builds(p.Enable, U8),
        st.builds(p.HelloReply, U8, U8, u32, u32, st.integers(0, 65535)),
        st.builds(p.Status, rates, rates, U8, st.integers(0, 65535), U8, u32),
        st.builds(p.Ack, U8, U8),
        st.builds(p.Nak, U8, U8, U8),
    )


@given(messages(), U8)
def test_round_trip(msg: p.Message, seq: int) -> None:
    raw = p.encode(msg, seq)
    assert p.decode_frame(raw) == p.Frame(seq, msg)
    assert p.Decoder().feed(raw) == [p.Frame(seq, msg)]


@given(messages(), U8, st.data())
def test_any_single_bit_error_is_detected(msg: p.Message, seq: int, data: st.DataObject) -> None:
    raw = bytearray(p.encode(msg, seq))
    bit = data.draw(st.integers(0, len(raw) * 8 - 1))
    raw[bit // 8] ^= 1 << (bit % 8)
    # Whatever the flipped bit hits (start, LEN, TYPE, payload, CRC), the frame must not come out.
    assert p.Decoder().feed(bytes(raw)) == []


@settings(max_examples=300)
@given(st.lists(st.tuples(st.binary(max_size=30), messages(), U8), min_size=1, max_size=6),
       st.binary(max_size=30))
def test_garbage_between_frames_never_yields_a_frame(
        items: list[tuple[bytes, p.Message, int]], tail: bytes) -> None:
    # Garbage without 0xA5 can never start a frame, so the frames come out exactly, in order.
    stream = bytearray()
    want = []
    for garbage, msg, seq in items:
        stream += garbage.replace(b'\xa5', b'\x00') + p.encode(msg, seq)
        want.append(p.Frame(seq, msg))
    stream += tail.replace(b'\xa5', b'\x00')
    assert p.Decoder().feed(bytes(stream)) == want


@settings(max_examples=300)
@given(st.binary(max_size=200))
def test_random_garbage_decodes_only_frames_with_a_valid_crc(garbage: bytes) -> None:
    # Random bytes (0xA5 allowed) may only yield a frame whose CRC really checks out.
    dec = p.Decoder()
    for frame in dec.feed(garbage):
        raw = p.encode(frame.msg, frame.seq)
        assert raw in garbage


@given(messages(), U8, st.binary(max_size=40), st.integers(1, 7))
def test_frame_survives_split_reads(msg: p.Message, seq: int, junk: bytes, chunk: int) -> None:
    data = junk.replace(b'\xa5', b'\x01') + p.encode(msg, seq)
    dec = p.Decoder()
    got = [f for i in range(0, len(data), chunk) for f in dec.feed(data[i:i + chunk])]
    assert got == [p.Frame(seq, msg)]
    assert dec.pending == 0


@pytest.mark.parametrize('vec', VECTORS['timed_streams'], ids=lambda v: v['name'])
def test_timed_stream_vectors(vec: dict[str, Any]) -> None:
    dec = p.Decoder(VECTORS['interbyte_timeout_ms'] / 1000.0)
    got: list[p.Frame] = []
    for c in vec['chunks']:
        got += dec.expire(c['t_ms'] / 1000.0)
        got += dec.feed(bytes.fromhex(c['hex']), c['t_ms'] / 1000.0)
    got += dec.expire(vec['end_ms'] / 1000.0)
    want = [p.Frame(e['seq'], p.message_from_fields(p.MsgType[e['type']], e['fields']))
            for e in vec['expect']]
    assert got == want
    assert (dec.crc_errors, dec.timeouts) == (vec['crc_errors'], vec['timeouts'])


def test_cut_frame_does_not_hide_the_estop_behind_it() -> None:
    """SET_RATES cut to its header, ESTOP, silence: the ESTOP comes out at the timeout."""
    dec = p.Decoder(0.01)
    data = p.encode(p.SetRates((1, 2, 3, 4)), 7)[:4] + p.encode(p.Estop(), 8)
    assert dec.feed(data, 5.0) == []
    assert dec.expire_at_s == pytest.approx(5.01)
    assert dec.expire(5.009) == []
    assert dec.expire(5.01) == [p.Frame(8, p.Estop())]
    assert dec.pending == 0 and dec.timeouts == 1
    assert p.Decoder().feed(data) == []  # without a timeout it would wait for ever


@settings(max_examples=300)
@given(st.lists(st.tuples(messages(), U8, st.integers(1, 21)), min_size=1, max_size=5),
       messages(), U8)
def test_after_silence_every_whole_frame_behind_cut_frames_comes_out(
        cuts: list[tuple[p.Message, int, int]], last: p.Message, seq: int) -> None:
    """Any run of cut frames followed by one whole frame, then silence: the whole one is read.

    (The cut frames may accidentally contain a valid frame; only the last one is asserted.
    A cut frame whose first missing byte is the byte that follows it is not cut: the bytes are
    those of a whole frame, so such streams are not drawn.)
    """
    dec = p.Decoder(0.01)
    parts = [p.encode(m, s)[:min(n, p.PAYLOAD_SIZE[m.TYPE] + p.OVERHEAD - 1)] for m, s, n in cuts]
    parts.append(p.encode(last, seq))
    for (m, s, _), part, after in zip(cuts, parts, parts[1:], strict=False):
        assume(p.encode(m, s)[len(part)] != after[0])
    stream = b''.join(parts)
    got = dec.feed(stream, 0.0) + dec.expire(1.0)
    assert got and got[-1] == p.Frame(seq, last)
    assert dec.pending == 0


@given(messages(), U8, st.integers(1, 30), st.floats(0.0, 0.0099))
def test_a_frame_split_by_a_gap_below_the_timeout_is_kept(
        msg: p.Message, seq: int, cut: int, gap_s: float) -> None:
    raw = p.encode(msg, seq)
    cut = min(cut, len(raw) - 1)
    dec = p.Decoder(0.01)
    assert dec.feed(raw[:cut], 1.0) == []
    assert dec.expire(1.0 + gap_s) == []
    assert dec.feed(raw[cut:], 1.0 + gap_s) == [p.Frame(seq, msg)]


def test_field_codecs_come_from_declared_types() -> None:
    assert p.FIELD_ARITY[p.Status] == (('position', 4), ('rate', 4), ('flags', None),
                                       ('crc_errors', None), ('last_rx_seq', None),
                                       ('uptime_ms', None))
    assert p.FIELD_ARITY[p.Hello] == ()
    with pytest.raises(p.ProtocolError, match='rate needs 4 values, got 3'):
        p.encode(p.SetRates((1, 2, 3)), 0)  # type: ignore[arg-type]
