"""The one odometry pose history (planner and fake camera): interpolation, bounds, policies."""
from __future__ import annotations

import math

import pytest
from apf_common.geometry import Pose2D, wrap_angle
from apf_common.pose_history import EXTRAPOLATE_MAX_GAP_S, REORDER_S, PoseHistory
from hypothesis import given, settings
from hypothesis import strategies as st


def test_interpolates_position_and_yaw_across_pi() -> None:
    h = PoseHistory(2.0)
    assert h.at(10.0, 0.1) is None and h.latest() is None and h.newest_t is None
    assert h.add(10.0, Pose2D(0.0, 0.0, math.pi - 0.1))
    assert h.add(10.1, Pose2D(1.0, 2.0, -math.pi + 0.1))  # +0.2 rad across the wrap
    p = h.at(10.05, 0.0)
    assert p is not None
    assert (p.x, p.y) == pytest.approx((0.5, 1.0))
    assert abs(wrap_angle(p.yaw - math.pi)) < 1e-9
    assert h.latest() == (10.1, Pose2D(1.0, 2.0, -math.pi + 0.1)) and h.newest_t == 10.1


def test_horizon_and_extrapolation_bounds() -> None:
    h = PoseHistory(1.0)
    for i in range(100):
        h.add(i * 0.05, Pose2D(i * 0.01, 0.0, 0.0))
    newest = 99 * 0.05
    assert h.at(newest - 1.5, 0.1) is None  # older than the horizon
    # A short extrapolation continues the newest motion (0.01 m per 0.05 s).
    assert h.at(newest + 0.05, 0.1) == Pose2D(pytest.approx(1.0), 0.0, 0.0)
    assert h.at(newest + 0.5, 0.1) is None  # too far in the future
    assert len(h) < 40  # old poses are dropped


@pytest.mark.parametrize('period_s', [0.02, 0.04])
def test_a_stamp_between_two_odometry_messages_is_where_the_robot_was(period_s: float) -> None:
    """Turning at 1 rad/s while driving: a stamp after the newest pose extrapolates its motion."""
    h = PoseHistory(2.0)
    for i in range(20):
        t = i * period_s
        h.add(t, Pose2D(0.2 * t, 0.0, math.pi - 0.5 + 1.0 * t))   # crosses +-pi on the way
    newest = 19 * period_s
    for dt in (0.25 * period_s, 0.5 * period_s, period_s):
        p = h.at(newest + dt, 0.15)
        assert p is not None
        assert p.x == pytest.approx(0.2 * (newest + dt))
        assert abs(wrap_angle(p.yaw - (math.pi - 0.5 + newest + dt))) < 1e-9
    h.add(newest + 0.5, Pose2D(9.0, 9.0, 0.0))   # after a gap: the newest pose as it is
    assert EXTRAPOLATE_MAX_GAP_S < 0.5
    assert h.at(newest + 0.55, 0.15) == Pose2D(9.0, 9.0, 0.0)


def test_refuses_non_finite_and_reordered_samples_restarts_when_time_goes_back() -> None:
    h = PoseHistory()
    assert h.add(2.0, Pose2D(1.0, 0.0, 0.0))
    assert not h.add(3.0, Pose2D(math.nan, 0.0, 0.0))
    assert not h.add(math.inf, Pose2D(0.0, 0.0, 0.0))
    assert not h.add(2.0 - 0.5 * REORDER_S, Pose2D(5.0, 0.0, 0.0))  # overtaken by a newer one
    assert h.at(2.0, 0.1) == Pose2D(1.0, 0.0, 0.0) and len(h) == 1
    assert h.add(2.0, Pose2D(1.5, 0.0, 0.0)) and len(h) == 1       # the same stamp replaces
    assert h.at(2.0, 0.0) == Pose2D(1.5, 0.0, 0.0)
    # Time went back by more (a bag replayed again, a simulator restarted): start again.
    assert h.add(2.0 - 2.0 * REORDER_S, Pose2D(7.0, 0.0, 0.0))
    assert len(h) == 1 and h.newest_t == 2.0 - 2.0 * REORDER_S


def test_a_bad_horizon_is_refused() -> None:
    for bad in (0.0, -1.0, math.nan):
        with pytest.raises(ValueError, match='horizon_s'):
            PoseHistory(bad)


@settings(max_examples=100, deadline=None)
@given(st.lists(st.tuples(st.floats(0.001, 0.2), st.floats(-5, 5), st.floats(-5, 5),
                          st.floats(-3.1, 3.1)), min_size=2, max_size=30),
       st.floats(0.0, 1.0))
def test_samples_are_reproduced_and_poses_stay_between_neighbours(
        steps: list[tuple[float, float, float, float]], f: float) -> None:
    h = PoseHistory(1e9)
    t, samples = 0.0, []
    for dt, x, y, yaw in steps:
        t += dt
        samples.append((t, Pose2D(x, y, yaw)))
        assert h.add(t, Pose2D(x, y, yaw))
    for ts, p in samples:
        got = h.at(ts, 0.0)
        assert got is not None and got.x == pytest.approx(p.x) and got.y == pytest.approx(p.y)
    (ta, a), (tb, b) = samples[-2], samples[-1]
    got = h.at(ta + f * (tb - ta), 0.0)
    assert got is not None and got.is_finite()
    assert min(a.x, b.x) - 1e-9 <= got.x <= max(a.x, b.x) + 1e-9
