"""The parameter-table mechanism: types, ranges, arrays, cross-field rules, misspelt names."""
from __future__ import annotations

from dataclasses import dataclass

import pytest
from apf_common.params import ParamError, ParamTable, param


@dataclass(frozen=True)
class _Table(ParamTable):
    TABLE_NAME = 'test'
    rate_hz: float = param(20.0, 'Rate [Hz].', 1.0, 200.0)
    count: int = param(3, 'Count.', 0, 10)
    mode: str = param('a', 'Mode.', choices=('a', 'b'))
    flag: bool = param(False, 'Flag.')
    cov: tuple[float, ...] = param((0.1, 0.2), 'Covariance.', 0.0, 1e3, length=2)
    port: str = param('/dev/x', 'Port.', read_only=True)

    def cross_errors(self) -> list[str]:
        return ['count must be below rate_hz'] if self.count >= self.rate_hz else []


def test_defaults_and_specs() -> None:
    t = _Table()
    specs = {s.name: s for s in t.specs()}
    assert specs['rate_hz'].kind == 'float' and specs['count'].kind == 'int'
    assert specs['cov'].kind == 'float_array' and specs['port'].read_only


def test_int_for_float_and_lists_for_arrays() -> None:
    t = _Table.from_mapping({'rate_hz': 20, 'cov': [1, 2]})
    assert isinstance(t.rate_hz, float) and t.cov == (1.0, 2.0)


@pytest.mark.parametrize(('values', 'match'), [
    ({'rate_hz': 'x'}, r'rate_hz: expected a number'),
    ({'rate_hz': float('nan')}, r'rate_hz: must be finite'),
    ({'rate_hz': 1e308}, r'rate_hz: 1e\+308 outside'),
    ({'count': 2.5}, r'count: expected an integer'),
    ({'mode': 'c'}, r"mode: 'c' is not one of a, b"),
    ({'flag': 1}, r'flag: expected true/false'),
    ({'cov': [float('nan'), 1.0]}, r'cov: must be finite'),
    ({'cov': [1.0]}, r'cov: expected 2 numbers'),
    ({'cov': [-1.0, 1.0]}, r'cov: -1.0 outside'),
    ({'rate_hz': 2.0, 'count': 5}, r'count must be below rate_hz'),
    ({'rate': 5.0}, r'unknown test parameter\(s\): rate \(did you mean rate_hz\?\)'),
])
def test_invalid_values_are_named(values: dict, match: str) -> None:
    with pytest.raises(ParamError, match=match):
        _Table.from_mapping(values)


def test_changes_on_top_of_a_base() -> None:
    base = _Table.from_mapping({'count': 7})
    t = _Table.from_mapping({'mode': 'b'}, base=base)
    assert t.count == 7 and t.mode == 'b'
    assert base.changed(t) == {'mode': 'b'}
