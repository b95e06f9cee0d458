"""The harness's missing(): a test whose tool is absent skips, and fails under make test."""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent

CASE = '''
from procs import missing

def test_needs_a_tool() -> None:
    missing('no such tool: install it')
'''


def _run(tmp_path: Path, require: str | None) -> subprocess.CompletedProcess[str]:
    case = tmp_path / 'test_case.py'
    case.write_text(CASE)
    env = {k: v for k, v in os.environ.items() if k != 'APF_REQUIRE_ALL_TESTS'}
    if require is not None:
        env['APF_REQUIRE_ALL_TESTS'] = require
    env['PYTHONPATH'] = os.pathsep.join([str(HERE), env.get('PYTHONPATH', '')])
    return subprocess.run([sys.executable, '-m', 'pytest', '-q', '-p', 'no:cacheprovider',
                           str(case)], capture_output=True, text=True, env=env, timeout=60,
                          cwd=tmp_path, check=False)


def test_missing_tool_skips_by_default(tmp_path: Path) -> None:
    res = _run(tmp_path, None)
    assert res.returncode == 0 and '1 skipped' in res.stdout, res.stdout + res.stderr


def test_missing_tool_fails_under_make_test(tmp_path: Path) -> None:
    assert os.environ.get('APF_REQUIRE_ALL_TESTS') in (None, '1')
    res = _run(tmp_path, '1')
    assert res.returncode == 1 and '1 failed' in res.stdout, res.stdout + res.stderr
    assert 'no such tool: install it' in res.stdout
