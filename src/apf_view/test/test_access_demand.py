from __future__ import annotations

import pytest
from apf_view.access import ACTIONS, AccessPolicy, same_origin
from apf_view.demand import Demand, Throttle


def test_loopback_without_token_allows_every_button() -> None:
    p = AccessPolicy('', loopback_only=True)
    assert p.controls_enabled and not p.token_required
    assert all(p.check(a, None).allowed for a in ACTIONS)


def test_with_a_token_only_the_token_opens_the_buttons() -> None:
    for loopback in (True, False):
        p = AccessPolicy('s3cret', loopback_only=loopback)
        assert p.check('pause', 's3cret').allowed
        for bad in (None, '', 's3cre', 's3cret ', 'S3CRET'):
            d = p.check('pause', bad)
            assert not d.allowed and 'token' in d.reason


def test_open_to_the_network_without_a_token_is_read_only() -> None:
    p = AccessPolicy('', loopback_only=False)
    assert not p.controls_enabled
    for a in ACTIONS:
        d = p.check(a, 'anything')
        assert not d.allowed and 'read-only' in d.reason


def test_unknown_action_refused() -> None:
    d = AccessPolicy('', True).check('drive_fast', None)
    assert not d.allowed and 'unknown action' in d.reason


@pytest.mark.parametrize(('origin', 'host', 'ok'), [
    (None, '127.0.0.1:8080', True),                          # not a browser
    ('http://127.0.0.1:8080', '127.0.0.1:8080', True),
    ('http://robot.local:8080', 'ROBOT.local:8080', True),
    ('http://evil.example', '127.0.0.1:8080', False),
    ('http://127.0.0.1:9999', '127.0.0.1:8080', False),
    ('null', '127.0.0.1:8080', False),
    ('http://127.0.0.1:8080', None, False),
])
def test_same_origin(origin: str | None, host: str | None, ok: bool) -> None:
    assert same_origin(origin, host) is ok


def test_demand_follows_viewers() -> None:
    d = Demand(always=['/odom'], page_topics=['/apf/status', '/odom'])
    assert d.wanted() == {'/odom'}
    d.foxglove_subscribe('/camera/image_raw', 1)
    d.foxglove_subscribe('/camera/image_raw', 2)
    assert d.wanted() == {'/odom', '/camera/image_raw'}
    d.foxglove_unsubscribe('/camera/image_raw', 1)
    assert d.foxglove_wants('/camera/image_raw')
    d.foxglove_unsubscribe('/camera/image_raw', 2)
    d.foxglove_unsubscribe('/camera/image_raw', 2)     # twice (disconnect after unsubscribe)
    assert d.wanted() == {'/odom'}
    assert d.page_opened() == 1 and d.page_opened() == 2
    assert d.wanted() == {'/odom', '/apf/status'}
    assert d.page_closed() == 1 and d.page_closed() == 0 and d.page_closed() == 0
    assert d.wanted() == {'/odom'}


@pytest.mark.parametrize(('in_hz', 'out_hz'), [(15.0, 5.0), (30.0, 5.0), (60.0, 7.0)])
def test_throttle_keeps_the_rate(in_hz: float, out_hz: float) -> None:
    th = Throttle(out_hz)
    passed = sum(th.allow(k / in_hz) for k in range(int(20 * in_hz)))
    assert abs(passed - 20 * out_hz) <= 1


def test_throttle_passes_slow_input_and_restarts_after_a_gap() -> None:
    th = Throttle(5.0)
    assert all(th.allow(t) for t in (0.0, 0.5, 1.0, 1.5))
    assert th.allow(100.0) and not th.allow(100.1) and th.allow(100.2)
    th.set_rate(1.0)
    assert th.allow(100.4) and not th.allow(101.0) and th.allow(101.4)


def test_throttle_due_does_not_use_up_a_slot() -> None:
    th = Throttle(5.0)
    assert th.due(0.0) and th.due(0.0) and th.allow(0.0)
    assert not th.due(0.1) and th.due(0.2) and th.allow(0.2)
