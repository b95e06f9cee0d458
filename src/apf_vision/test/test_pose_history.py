"""The fake camera's odometry history: the pose at a frame's capture time."""
from __future__ import annotations

import math

import pytest
from apf_common.geometry import Pose2D
from apf_vision.pose_history import PoseHistory
from hypothesis import given, settings
from hypothesis import strategies as st


def test_interpolates_between_and_extrapolates_past_the_newest_with_a_bound() -> None:
    h = PoseHistory(max_extrapolation_s=0.1)
    assert h.at(1.0) is None
    assert h.add(1.0, Pose2D(0.0, 0.0, 3.0))
    assert h.add(1.5, Pose2D(1.0, 2.0, -3.0))  # yaw crosses ±pi: the short way round
    mid = h.at(1.25)
    assert mid is not None
    assert (mid.x, mid.y) == pytest.approx((0.5, 1.0))
    assert abs(abs(mid.yaw) - math.pi) < 1e-9
    ahead = h.at(1.55)  # 0.05 s past the newest at the last velocity (2, 4) m/s
    assert ahead is not None and (ahead.x, ahead.y) == pytest.approx((1.1, 2.2))
    far = h.at(10.0)  # bounded to 0.1 s
    assert far is not None and (far.x, far.y) == pytest.approx((1.2, 2.4))
    before = h.at(0.0)
    assert before == Pose2D(0.0, 0.0, 3.0)


def test_refuses_non_finite_and_stale_samples() -> None:
    h = PoseHistory()
    assert h.add(2.0, Pose2D(1.0, 0.0, 0.0))
    assert not h.add(3.0, Pose2D(math.nan, 0.0, 0.0))
    assert not h.add(math.inf, Pose2D(0.0, 0.0, 0.0))
    assert not h.add(1.0, Pose2D(5.0, 0.0, 0.0))  # older than the newest
    assert h.at(2.5) == Pose2D(1.0, 0.0, 0.0) and len(h) == 1


@settings(max_examples=100, deadline=None)
@given(st.lists(st.tuples(st.floats(0.001, 0.2), st.floats(-5, 5), st.floats(-5, 5),
                          st.floats(-3.1, 3.1)), min_size=2, max_size=30),
       st.floats(0.0, 1.0))
def test_samples_are_reproduced_and_poses_stay_between_neighbours(
        steps: list[tuple[float, float, float, float]], f: float) -> None:
    h = PoseHistory(keep_s=1e9)
    t, samples = 0.0, []
    for dt, x, y, yaw in steps:
        t += dt
        samples.append((t, Pose2D(x, y, yaw)))
        assert h.add(t, Pose2D(x, y, yaw))
    for ts, p in samples:
        got = h.at(ts)
        assert got is not None and got.x == pytest.approx(p.x) and got.y == pytest.approx(p.y)
    (ta, a), (tb, b) = samples[-2], samples[-1]
    got = h.at(ta + f * (tb - ta))
    assert got is not None and got.is_finite()
    assert min(a.x, b.x) - 1e-9 <= got.x <= max(a.x, b.x) + 1e-9
