"""mock_mcu's UART model: byte time, queueing, fault injection; its limit flags."""
from __future__ import annotations

import io
import random

import pytest
from apf_base_driver.mock_mcu import MockMcu, Wire, WireModel, parse_args


def test_chunk_arrives_after_its_wire_time_and_queues_behind_the_previous() -> None:
    w = Wire(WireModel(baud=115200), random.Random(0))
    w.push(b'x' * 22, 1.0)
    w.push(b'y' * 8, 1.0)
    assert w.pop_due(1.0 + 22 * 10 / 115200 - 1e-6) == []
    first = w.pop_due(1.0 + 22 * 10 / 115200)
    assert [d for _, d, _ in first] == [b'x' * 22]
    (due, data, _), = w.pop_due(2.0)
    assert data == b'y' * 8 and due == pytest.approx(1.0 + 30 * 10 / 115200)


def test_latency_added_once_per_direction() -> None:
    w = Wire(WireModel(baud=115200, latency_s=0.004), random.Random(0))
    w.push(b'abc', 0.0)
    (due, _, _), = w.pop_due(1.0)
    assert due == pytest.approx(3 * 10 / 115200 + 0.004)


def test_corruption_rate_and_drop_rate() -> None:
    w = Wire(WireModel(corrupt_rate=0.01), random.Random(1))
    clean = bytes(range(256)) * 40
    w.push(clean, 0.0)
    (_, got, _), = w.pop_due(10.0)
    flipped = sum(a != b for a, b in zip(clean, got, strict=True))
    assert 60 < flipped < 150  # ≈ 1 % of 10240, one bit each
    assert all(bin(a ^ b).count('1') == 1 for a, b in zip(clean, got, strict=True) if a != b)
    d = Wire(WireModel(drop_rate=0.5), random.Random(2))
    for i in range(1000):
        d.push(b'f', float(i))
    assert 400 < len(d.pop_due(1e9)) < 600


def test_bad_flags_are_refused() -> None:
    with pytest.raises(SystemExit):
        parse_args(['--corrupt-rate', '2'])
    with pytest.raises(SystemExit):
        parse_args(['--state-rate-hz', '5'])


def test_limit_flags_reach_the_simulated_mcu() -> None:
    default = MockMcu(parse_args([]), out=io.StringIO())
    try:
        c = default.sim.config
        assert (c.max_step_rate, c.max_step_accel, c.watchdog_ms, c.stop_decel) == \
            (4000, 4000, 300, 40000)
    finally:
        default.close()
    mcu = MockMcu(parse_args(['--max-step-rate', '3000', '--max-step-accel', '5000',
                              '--watchdog-ms', '200', '--stop-decel', '20000']), out=io.StringIO())
    try:
        c = mcu.sim.config
        assert (c.max_step_rate, c.max_step_accel, c.watchdog_ms, c.stop_decel) == \
            (3000, 5000, 200, 20000)
    finally:
        mcu.close()
