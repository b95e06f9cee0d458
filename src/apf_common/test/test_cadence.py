"""Cadence: due at a rate on the clock, whatever the call rate; restarts after a gap or a jump."""
from __future__ import annotations

import pytest
from apf_common.cadence import Cadence


@pytest.mark.parametrize('call_hz', [20.0, 25.0, 33.0, 50.0])
def test_the_average_rate_is_kept_whatever_the_call_rate(call_hz: float) -> None:
    c = Cadence()
    n = sum(c.due(k / call_hz, 0.2) for k in range(int(10 * call_hz)))   # 10 s at 5 Hz
    assert n == pytest.approx(50, abs=1)


def test_restarts_after_a_gap_and_a_clock_going_back() -> None:
    c = Cadence()
    assert c.due(0.0, 0.1) and not c.due(0.05, 0.1) and c.due(0.101, 0.1)
    assert c.due(5.0, 0.1)                       # a gap: due at once, no burst after it
    assert not c.due(5.05, 0.1) and c.due(5.101, 0.1)
    assert c.due(1.0, 0.1)                       # the clock went back: due, restarted there
    assert not c.due(1.05, 0.1)
    c.restart(1.07, 0.1)                         # published out of turn
    assert not c.due(1.12, 0.1) and c.due(1.171, 0.1)
