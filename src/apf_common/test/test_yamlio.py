"""Strict YAML: numbers as users write them, bounded, no aliases, one-line errors."""
from __future__ import annotations

from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from apf_common import yamlio


@pytest.mark.parametrize(('text', 'value'), [
    ('1e3', 1000.0), ('.5', 0.5), ('-2E-3', -0.002), ('1.', 1.0), ('7', 7), ('+3.5e+2', 350.0),
    ('0x10', 16), ('.inf', float('inf')), ('abc', 'abc'),
])
def test_scalars(text: str, value: object) -> None:
    assert yamlio.loads(f'v: {text}')['v'] == value


@pytest.mark.parametrize(('text', 'match'), [
    ('a: &x [1, 2]\nb: *x', 'aliases'),
    ('a: 1\na: 2', 'duplicate key'),
    ('v: ' + '9' * 400, 'too large'),
    ('[' * 100 + ']' * 100, 'deeper'),
    ('a: [unclosed', 'not valid YAML'),
])
def test_refusals(text: str, match: str) -> None:
    with pytest.raises(yamlio.YamlError, match=match):
        yamlio.loads(text)


def test_file_bounds(tmp_path: Path) -> None:
    p = tmp_path / 'big.yaml'
    p.write_text('a: ' + 'x' * 2000)
    with pytest.raises(yamlio.YamlError, match='larger than the limit'):
        yamlio.load(p, max_bytes=1000)
    p.write_bytes(b'a: 1\x00')
    with pytest.raises(yamlio.YamlError, match='binary'):
        yamlio.load(p)
    with pytest.raises(yamlio.YamlError, match='cannot read'):
        yamlio.load(tmp_path / 'missing.yaml')


def test_check_keys_names_nearest() -> None:
    with pytest.raises(yamlio.YamlError, match=r'w\.obstacle: unknown key \(did you mean '
                                               r'obstacles\?\)'):
        yamlio.check_keys({'obstacle': 1}, ('obstacles', 'start'), 'w')


@settings(max_examples=300, deadline=None)
@given(st.text(max_size=200))
def test_any_text_is_a_value_or_a_yaml_error(text: str) -> None:
    try:
        yamlio.loads(text)
    except yamlio.YamlError:
        pass
