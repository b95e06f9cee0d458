"""A short run of the fuzz campaign (make bench runs the long one): no violation, all exercised."""
from __future__ import annotations

import random

import pytest

from apf_base_driver import fuzz


def test_short_fuzz_campaign_finds_no_violation_and_exercises_every_rule() -> None:
    results = {r.target: r for r in fuzz.run(300, seed=7)}
    for r in results.values():
        assert r.violations == 0, f'{r.target}: {r.first_violation}'
        assert r.inputs == 300
    assert results['decoder'].counts['timeouts'] > 100
    assert results['decoder'].counts['crc_errors'] > 50
    assert results['mcu_sim'].counts['stale_refused'] > 50
    gate = results['status_gate'].counts
    assert all(gate.get(v, 0) > 0 for v in ('accept', 'jump', 'stale', 'duplicate', 'future'))
    kin_counts = results['kinematics'].counts
    assert kin_counts['out_of_range'] > 0 and kin_counts['non_finite'] > 0
    assert results['params'].counts['refused'] > 0


def test_a_violation_is_reported_not_hidden(monkeypatch: pytest.MonkeyPatch) -> None:
    """The campaign can fail: a kinematics that ignores the limit is caught."""
    from apf_base_driver import kinematics as kin

    def broken(p: kin.KinematicsParams, t: kin.Twist2D) -> kin.StepCommand:
        return kin.StepCommand((10**9, 0, 0, 0), 1.0, t)

    monkeypatch.setattr(fuzz.kin, 'twist_to_step_rates', broken)
    res = fuzz.fuzz_kinematics(50, random.Random(1))
    assert res.violations > 0 and 'above' in res.first_violation
