"""Strict JSON out (apf_common.jsonio)."""
from __future__ import annotations

import json
import math

import pytest
from apf_common.jsonio import dumps, json_safe
from hypothesis import given
from hypothesis import strategies as st

values = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats() | st.text(max_size=5),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=3), inner,
                                                                 max_size=4),
    max_leaves=20)


def _strict(text: str) -> object:
    def refuse(token: str) -> None:
        raise AssertionError(f'{token} in strict JSON')
    return json.loads(text, parse_constant=refuse)


@given(values)
def test_any_value_is_written_as_strict_json_with_finite_numbers_kept(value: object) -> None:
    back = _strict(dumps(value))

    def same(a: object, b: object) -> bool:
        if isinstance(a, float):
            return b is None if not math.isfinite(a) else b == a
        if isinstance(a, list | tuple):
            return isinstance(b, list) and len(a) == len(b) and all(map(same, a, b))
        if isinstance(a, dict):
            return isinstance(b, dict) and a.keys() == b.keys() and all(
                same(a[k], b[k]) for k in a)
        return a == b
    assert same(value, back)


def test_non_finite_become_null_and_non_json_is_an_error_where_written() -> None:
    assert json_safe((1.0, math.inf, [math.nan])) == [1.0, None, [None]]
    assert dumps({'a': -math.inf}) == '{"a": null}'
    with pytest.raises(TypeError):
        dumps({'a': object()})
