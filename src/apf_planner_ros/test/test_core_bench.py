"""Shortest paths (visibility graph), benchmark scenes, the bench CLI."""
from __future__ import annotations

import itertools
import json
import math

import numpy as np
import pytest
from apf_planner_ros.core.geometry import segment_clearances, shortest_path

from apf_planner_ros import bench


def around_circle(a: float, r: float) -> float:
    """Exact shortest length from (-a, 0) to (a, 0) around a circle of radius r at the origin."""
    tangent = math.sqrt(a * a - r * r)
    arc = r * (math.pi - 2.0 * math.acos(r / a))
    return 2.0 * tangent + arc


def test_shortest_path_free_and_around_one_circle() -> None:
    free = shortest_path(np.array([0.0, 0.0]), np.array([10.0, 0.0]),
                         np.array([[5.0, 5.0, 1.0]]), 0.0)
    assert free is not None and free.length == pytest.approx(10.0)
    obs = np.array([[0.0, 0.0, 3.0]])
    path = shortest_path(np.array([-20.0, 0.0]), np.array([20.0, 0.0]), obs, 1.0, sides=32)
    assert path is not None
    exact = around_circle(20.0, 4.0)
    assert exact <= path.length <= exact / math.cos(math.pi / 32) + 1e-9
    pts = np.vstack([[-20.0, 0.0], path.waypoints])
    for a, b in itertools.pairwise(pts):
        assert segment_clearances(a, b, obs, 1.0).min() >= -1e-9


def test_shortest_path_none_when_enclosed_or_inside() -> None:
    ring = np.array([[10 * math.cos(a), 10 * math.sin(a), 2.5]
                     for a in np.linspace(0, 2 * math.pi, 16, endpoint=False)])
    assert shortest_path(np.array([0.0, 0.0]), np.array([30.0, 0.0]), ring, 0.5) is None
    assert shortest_path(np.array([0.0, 0.0]), np.array([30.0, 0.0]),
                         np.array([[0.0, 0.0, 1.0]]), 0.0) is None


def test_scenes_are_seeded_and_follow_the_distribution() -> None:
    cfg = bench.BenchConfig()
    a, b = bench.make_scene(5, 3, cfg), bench.make_scene(5, 3, cfg)
    np.testing.assert_array_equal(a.obstacles, b.obstacles)
    assert not np.array_equal(a.obstacles, bench.make_scene(6, 3, cfg).obstacles)
    for i in range(40):
        s = bench.make_scene(2, i, cfg)
        length = float(np.hypot(*(s.goal - s.start)))
        assert cfg.length_min <= length <= cfg.length_max
        assert length - 1e-9 <= s.shortest
        for point in (s.start, s.goal):
            gaps = np.hypot(*(point - s.obstacles[:, :2]).T) - s.obstacles[:, 2] - 1.0
            assert gaps.min() >= cfg.end_clearance
        if s.subset == 'collinear':
            u = (s.goal - s.start) / length
            rel = s.obstacles[0, :2] - s.start
            assert abs(u[0] * rel[1] - u[1] * rel[0]) < 1e-9 * length
            assert s.shortest > length + 1e-6      # the line really is blocked
    assert {bench.make_scene(2, i, cfg).subset for i in range(2)} == {'general', 'collinear'}


def test_small_bench_robust_beats_sun() -> None:
    rows, _ = bench.run(16, 3, 1, ['sun', 'robust'], bench.BenchConfig(), progress=False)
    summary = bench.summarise(rows, ['sun', 'robust'])
    for subset in bench.SUBSETS:
        robust = summary[subset]['robust']
        assert robust['scenes'] == 8
        assert robust['success_pct'] == 100.0 and robust['collision_pct'] == 0.0
        assert robust['path_ratio_mean'] < 1.15
        assert robust['min_clearance_min'] > 0.0


def test_bench_cli_json(capsys: pytest.CaptureFixture[str]) -> None:
    assert bench.main(['--scenes', '4', '--jobs', '1', '--json', '--method', 'sun',
                       '--method', 'robust', '--no-progress']) == 0
    out = json.loads(capsys.readouterr().out)
    assert out['scenes'] == 4 and set(out['subsets']) == {'general', 'collinear'}
    assert set(out['subsets']['general']) == {'sun', 'robust'}
    assert out['micro'] is None
    assert out['config']['mode'] == 'paper'
    assert bench.main(['--scenes', '2', '--jobs', '1', '--json', '--kinematic', '--method',
                       'robust', '--no-progress']) == 0
    kin = json.loads(capsys.readouterr().out)
    assert kin['config']['mode'] == 'kinematic'
    assert kin['subsets']['general']['robust']['success_pct'] == 100.0
    assert bench.main(['--scenes', '0']) == 2
    assert bench.main(['--method', 'astar']) == 2


def test_micro_benchmark_rows() -> None:
    rows = bench.micro_benchmark(repeat=1)
    assert [r['obstacles'] for r in rows] == [1.0, 10.0, 100.0]
    for r in rows:
        assert r['vectorised_us'] > 0 and r['loop_math_us'] > 0 and r['loop_rows_us'] > 0


def test_circles_python_path_matches_numpy() -> None:
    from apf_planner_ros.core.geometry import Circles, segment_min_clearance

    rng = np.random.default_rng(4)
    for n in (1, 5, 12, 30):
        centres, radii = rng.uniform(-10, 10, (n, 2)), rng.uniform(0, 3, n)
        circles = Circles(centres, radii)
        assert (circles.rows is None) == (n > 12)
        for _ in range(20):
            a, b = rng.uniform(-12, 12, 2), rng.uniform(-12, 12, 2)
            want = segment_min_clearance(a, b, centres, radii)
            assert circles.segment_min_clearance(a, b) == pytest.approx(want, abs=1e-12)
        assert circles.segment_min_clearance(a, a) == pytest.approx(
            segment_min_clearance(a, a, centres, radii), abs=1e-12)
