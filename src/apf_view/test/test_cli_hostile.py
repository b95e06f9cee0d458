"""Hostile input to ``python -m apf_view.layout``: one line on stderr, exit 2, no traceback."""
from __future__ import annotations

import subprocess
import sys
from typing import Any

import pytest

PROG = 'python -m apf_view.layout'


def run_layout(args: list[str], **kw: Any) -> subprocess.CompletedProcess[str]:
    kw.setdefault('stdout', subprocess.PIPE)
    return subprocess.run([sys.executable, '-m', 'apf_view.layout', *args], stderr=subprocess.PIPE,
                          text=True, timeout=60, check=False, **kw)


def assert_one_line_2(res: subprocess.CompletedProcess[str], match: str) -> None:
    both = (res.stdout or '') + res.stderr
    assert 'Traceback' not in both and 'Exception ignored' not in both, both
    assert res.returncode == 2, both
    lines = res.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith(f'{PROG}: '), res.stderr
    assert match in res.stderr


@pytest.mark.parametrize(('args', 'match'), [
    (['--bogus'], 'unrecognized arguments: --bogus'),
    (['out.json'], 'unrecognized arguments: out.json'),
])
def test_layout_refuses_arguments_it_does_not_take(args: list[str], match: str) -> None:
    res = run_layout(args)
    assert_one_line_2(res, match)
    assert res.stdout == ''


def test_layout_to_a_full_device_is_one_line() -> None:
    with open('/dev/full', 'w') as full:
        assert_one_line_2(run_layout([], stdout=full), 'No space left on device')


def test_layout_with_stdout_closed_is_one_line() -> None:
    assert_one_line_2(run_layout([], stdout=None, pass_fds=(), close_fds=True,
                                 preexec_fn=_close_stdout), 'standard output is closed')


def _close_stdout() -> None:
    import os
    os.close(1)


def test_layout_prints_the_shipped_json() -> None:
    from apf_view.layout import layout_json
    res = run_layout([])
    assert res.returncode == 0 and res.stderr == '' and res.stdout == layout_json()
