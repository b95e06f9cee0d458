"""Regenerate protocol_vectors.json: ``python test/vectors/generate_vectors.py``.

The vectors are shared with the firmware's C codec. Only regenerate when PROTOCOL.md changes; the
test ``test_protocol_vectors.py`` checks the Python codec against the committed file, and checks
the committed file against hand-laid bytes from PROTOCOL.md, so a codec bug cannot hide by
regenerating.
"""
from __future__ import annotations

import json
import random
from pathlib import Path
from typing import Any

from apf_base_driver import protocol as p

HERE = Path(__file__).resolve().parent


def frame_entry(name: str, msg: p.Message, seq: int) -> dict[str, Any]:
    return {'name': name, 'type': msg.TYPE.name, 'seq': seq, 'fields': p.message_fields(msg),
            'hex': p.encode(msg, seq).hex()}


def expect(frames: list[p.Frame]) -> list[dict[str, Any]]:
    return [{'type': f.msg.TYPE.name, 'seq': f.seq, 'fields': p.message_fields(f.msg)}
            for f in frames]


def stream_entry(name: str, data: bytes, note: str) -> dict[str, Any]:
    d = p.Decoder()
    frames = d.feed(data)
    # Byte-at-a-time must give the same result (split reads).
    d2 = p.Decoder()
    frames2 = [f for b in data for f in d2.feed(bytes((b,)))]
    assert frames == frames2, name
    assert d.crc_errors == d2.crc_errors, name
    return {'name': name, 'note': note, 'hex': data.hex(), 'expect': expect(frames),
            'crc_errors': d.crc_errors}


def timed_entry(name: str, chunks: list[tuple[int, bytes]], end_ms: int,
                note: str) -> dict[str, Any]:
    """A stream with arrival times: the microcontroller's inter-byte timeout applies."""
    d = p.Decoder(p.MCU_INTERBYTE_TIMEOUT_S)
    frames: list[p.Frame] = []
    for t_ms, data in chunks:
        frames += d.expire(t_ms / 1000.0)
        frames += d.feed(data, t_ms / 1000.0)
    frames += d.expire(end_ms / 1000.0)
    return {'name': name, 'note': note,
            'chunks': [{'t_ms': t, 'hex': data.hex()} for t, data in chunks], 'end_ms': end_ms,
            'expect': expect(frames), 'crc_errors': d.crc_errors, 'timeouts': d.timeouts}


def flip(data: bytes, byte: int, bit: int) -> bytes:
    b = bytearray(data)
    b[byte] ^= 1 << bit
    return bytes(b)


def main() -> None:
    status = p.Status(position=(123456, -123456, 2**31 - 1, -(2**31)), rate=(1000, -1000, 0, 4000),
                      flags=int(p.StatusFlag.ENABLED | p.StatusFlag.RATE_CLAMPED), crc_errors=3,
                      last_rx_seq=200, uptime_ms=4_000_000_000)
    frames = [
        frame_entry('hello', p.Hello(), 0),
        frame_entry('set_rates_doc_example', p.SetRates((1000, -1000, 0, 250)), 7),
        frame_entry('set_rates_zero', p.SetRates((0, 0, 0, 0)), 255),
        frame_entry('set_rates_extremes', p.SetRates((2**31 - 1, -(2**31), 1, -1)), 128),
        frame_entry('set_rates_a5_bytes', p.SetRates((-1515870811, 165, 0, 0)), 0xA5),
        frame_entry('heartbeat', p.Heartbeat(), 1),
        frame_entry('estop', p.Estop(), 2),
        frame_entry('clear_estop', p.ClearEstop(), 3),
        frame_entry('enable_1', p.Enable(1), 4),
        frame_entry('enable_0', p.Enable(0), 5),
        frame_entry('get_status', p.GetStatus(), 6),
        frame_entry('hello_reply', p.HelloReply(p.PROTOCOL_VERSION, 4, 8000, 16000, 300), 0),
        frame_entry('status', status, 42),
        frame_entry('status_power_up', p.Status((0, 0, 0, 0), (0, 0, 0, 0), 0, 0, 0, 0), 0),
        frame_entry('ack_set_rates', p.Ack(seq=7, type=int(p.MsgType.SET_RATES)), 9),
        frame_entry('nak_estop_active', p.Nak(seq=8, type=int(p.MsgType.SET_RATES),
                                              error=int(p.NakError.ESTOP_ACTIVE)), 10),
        frame_entry('nak_bad_payload', p.Nak(seq=4, type=int(p.MsgType.ENABLE),
                                             error=int(p.NakError.BAD_PAYLOAD)), 11),
        frame_entry('nak_stale_seq', p.Nak(seq=7, type=int(p.MsgType.SET_RATES),
                                           error=int(p.NakError.STALE_SEQ)), 12),
    ]
    hello = p.encode(p.Hello(), 0)
    hb = p.encode(p.Heartbeat(), 1)
    rates = p.encode(p.SetRates((1000, -1000, 0, 250)), 7)
    ack = p.encode(p.Ack(7, 2), 9)
    st = p.encode(status, 42)
    rng = random.Random(6)
    garbage = bytes(rng.randrange(256) for _ in range(40)).replace(b'\xa5', b'\x5a')
    streams = [
        stream_entry('garbage_around_frame', garbage[:13] + hello + garbage[13:],
                     'random garbage (no 0xA5) before and after one HELLO'),
        stream_entry('back_to_back', hello + rates + hb + ack + st,
                     'five frames with nothing between them'),
        stream_entry('start_bytes_in_garbage', b'\xa5\xa5\xa5' + hello,
                     'repeated 0xA5: LEN=0xA5 > 64 drops each, the third starts the HELLO'),
        stream_entry('wrong_len_for_type', bytes.fromhex('a50200010000') + hb,
                     'LEN 2 for HELLO is not a frame start; the HEARTBEAT after it is found'),
        stream_entry('unknown_type', bytes.fromhex('a50000ee1234') + hb,
                     'unknown TYPE 0xEE: drop the start byte'),
        stream_entry('payload_bit_flip', flip(rates, 10, 3) + hb,
                     'one bit flipped in SET_RATES payload: CRC error, nothing acted on; '
                     'the HEARTBEAT after it decodes'),
        stream_entry('crc_bit_flip', flip(rates, len(rates) - 1, 7) + ack,
                     'one bit flipped in the CRC: CRC error; ACK after it decodes'),
        stream_entry('seq_bit_flip', flip(hello, 2, 0) + hb,
                     'SEQ bit flipped in HELLO: CRC error'),
        stream_entry('truncated_frame_hides_frame', rates[:9] + ack + rates + hb,
                     'a SET_RATES cut after 9 bytes; the ACK that follows is inside its claimed '
                     'length; CRC fails, the scan restarts after the start byte and finds ACK, '
                     'SET_RATES, HEARTBEAT'),
        stream_entry('a5_inside_payload', p.encode(p.SetRates((-1515870811, 165, 0, 0)), 0xA5)
                     + hello, 'payload and SEQ full of 0xA5 bytes decode normally'),
        stream_entry('only_garbage', garbage + b'\xa5\x40\x00\x02' + garbage[:5],
                     'garbage and an implausible header: no frame'),
        stream_entry('incomplete_tail', hello + rates[:12],
                     'HELLO, then the first 12 bytes of a SET_RATES: only HELLO (tail waits)'),
    ]
    estop = p.encode(p.Estop(), 8)
    timeout_ms = round(p.MCU_INTERBYTE_TIMEOUT_S * 1000)
    timed = [
        timed_entry('cut_set_rates_then_estop', [(1000, rates[:4] + estop)], 1000 + timeout_ms,
                    'a SET_RATES cut to its header, an ESTOP, then silence: at the inter-byte '
                    'timeout the cut frame is dropped and the ESTOP behind it is read'),
        timed_entry('cut_set_rates_then_estop_before_timeout', [(1000, rates[:4] + estop)],
                    999 + timeout_ms, 'the same, 1 ms before the timeout: nothing yet'),
        timed_entry('split_within_timeout', [(0, rates[:10]), (timeout_ms - 1, rates[10:] + hb)],
                    100, 'a frame split by a gap just under the timeout decodes whole'),
        timed_entry('split_beyond_timeout', [(0, rates[:10]), (timeout_ms, rates[10:] + hb)],
                    100, 'the same gap reaching the timeout: the first part is dropped before '
                         'the rest arrives; the HEARTBEAT after it decodes'),
        timed_entry('header_then_late_estop', [(0, rates[:4]), (50, estop)], 100,
                    'a lone header, then an ESTOP 50 ms later: the header expired first'),
        timed_entry('start_bytes_then_quiet', [(0, b'\xa5\x10\x07')], 100,
                    'an unfinished header expires too'),
    ]
    doc = {
        'protocol_version': p.PROTOCOL_VERSION,
        'description': 'Test vectors for PROTOCOL.md. frames: each message encoded with the given '
                       'seq and fields must give hex, and decoding hex must give them back. '
                       'streams: feeding hex to a fresh decoder (all at once or byte by byte) '
                       'must yield exactly expect, and count crc_errors CRC failures. '
                       'timed_streams: chunks arrive at t_ms; before each chunk and at end_ms an '
                       'unfinished frame whose last byte is interbyte_timeout_ms old is dropped '
                       '(timeouts counts them); expect, crc_errors and timeouts as for streams.',
        'interbyte_timeout_ms': timeout_ms,
        'crc_check': {'input_ascii': '123456789', 'crc16_ccitt_false': '0x29b1'},
        'frames': frames,
        'streams': streams,
        'timed_streams': timed,
    }
    (HERE / 'protocol_vectors.json').write_text(json.dumps(doc, indent=1) + '\n')


if __name__ == '__main__':
    main()
