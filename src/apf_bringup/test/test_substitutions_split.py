"""The runner's linear shell splitter gives shlex.split's words (what ros2 launch uses)."""
from __future__ import annotations

import shlex

import pytest
from apf_bringup.errors import LaunchFileError
from apf_bringup.substitutions import MAX_TOKEN_CHARS, shell_split
from hypothesis import given, settings
from hypothesis import strategies as st

TEXT = st.text(alphabet=st.sampled_from(list("ab '\"\\ \t\n$(){}x=")), max_size=40)


@settings(max_examples=3000, deadline=None)
@given(TEXT)
def test_same_words_or_errors_as_shlex(text: str) -> None:
    try:
        want: list[str] | None = shlex.split(text)
    except ValueError:
        want = None
    try:
        got: list[str] | None = shell_split(text)
    except LaunchFileError:
        got = None
    assert got == want


@pytest.mark.parametrize(('text', 'words'), [
    ('', []), ('a  b', ['a', 'b']), ("--world '/a b/w.yaml'", ['--world', '/a b/w.yaml']),
    ('"a \\" b"', ['a " b']), ('a\\ b', ['a b']), ("''", ['']), ('x"y"\'z\'', ['xyz']),
    ('"\\$x"', ['\\$x']),
])
def test_examples(text: str, words: list[str]) -> None:
    assert shell_split(text) == words


@pytest.mark.parametrize('text', ["'open", '"open', 'trailing\\'])
def test_quoting_errors_say_what(text: str) -> None:
    with pytest.raises(LaunchFileError, match=r'closing quotation|backslash at the end'):
        shell_split(text)


@pytest.mark.parametrize('word', ['x' * (MAX_TOKEN_CHARS + 1), '\\x' * (MAX_TOKEN_CHARS + 1),
                                  '"' + 'x\\"' * MAX_TOKEN_CHARS + '"'])
def test_word_bound(word: str) -> None:
    with pytest.raises(LaunchFileError, match='longer than'):
        shell_split(f'echo {word}')
