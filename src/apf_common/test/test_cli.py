"""The command-line helpers: ranged types, one-line parser errors, and the main() guard."""
from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

import pytest
from apf_common.params import ParamError
from apf_common.world import WorldError
from hypothesis import given
from hypothesis import strategies as st

from apf_common import cli


def _parser() -> cli.Parser:
    ap = cli.Parser(prog='tool')
    ap.add_argument('--n', type=cli.int_in(1, 100))
    ap.add_argument('--x', type=cli.float_in(-1.0, 1.0))
    ap.add_argument('--name', type=cli.nonempty)
    ap.add_argument('--out', type=cli.output_file)
    ap.add_argument('--set', type=cli.name_value, action='append', default=[])
    return ap


@pytest.mark.parametrize(('args', 'match'), [
    (['--n', '0'], 'argument --n: 0 outside 1..100'),
    (['--n', '-5'], 'argument --n: -5 outside 1..100'),
    (['--n', '1e3'], "argument --n: expected an integer in 1..100, got '1e3'"),
    (['--n', '9' * 30], f'argument --n: {"9" * 30} outside 1..100'),
    (['--n', '9' * 5000], '... (5000 characters)'),
    (['--x', 'nan'], "argument --x: must be a finite number, got 'nan'"),
    (['--x=-inf'], "must be a finite number, got '-inf'"),
    (['--x', '1e999'], "must be a finite number, got '1e999'"),
    (['--x', '1.5'], 'argument --x: 1.5 outside -1..1'),
    (['--x', 'one'], "expected a number in -1..1, got 'one'"),
    (['--name', '  '], 'argument --name: must not be empty'),
    (['--out', '/nonexistent_dir/x.yaml'], "directory '/nonexistent_dir' does not exist"),
    (['--out', '/proc/x/y.yaml'], "directory '/proc/x' does not exist"),
    (['--out', '/'], "'/' is a directory, not a file"),
    (['--set', 'speed'], "argument --set: expected NAME=VALUE, got 'speed'"),
    (['--set', '=1'], 'expected NAME=VALUE'),
    (['--set', 'a=[1,'], 'argument --set: a: not valid YAML'),
    (['--set', 'a=*x'], 'YAML aliases'),
    (['--bogus\nsecond line'], 'unrecognized arguments: --bogus second line'),
])
def test_parser_refuses_in_one_line(args: list[str], match: str,
                                    capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        _parser().parse_args(args)
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert match in err
    assert err.count('\n') == 1 and err.endswith('; see tool --help\n')
    assert len(err) < 600


def test_parser_accepts_good_values(tmp_path: Path) -> None:
    a = _parser().parse_args(['--n', '100', '--x', '-1', '--name', 'fig10', '--out',
                              str(tmp_path / 'o.png'), '--set', 'xi=1e-3', '--set', 'on=true'])
    assert (a.n, a.x, a.name, a.out) == (100, -1.0, 'fig10', tmp_path / 'o.png')
    assert dict(a.set) == {'xi': 1e-3, 'on': True}


@given(st.integers())
def test_int_in_takes_exactly_the_range(v: int) -> None:
    parse = cli.int_in(-10, 1000)
    if -10 <= v <= 1000:
        assert parse(str(v)) == v
    else:
        with pytest.raises(argparse.ArgumentTypeError, match=r'outside -10\.\.1000'):
            parse(str(v))


@given(st.floats(allow_nan=True, allow_infinity=True))
def test_float_in_takes_finite_values_in_the_range(v: float) -> None:
    parse = cli.float_in(0.0, 2.5)
    if 0.0 <= v <= 2.5:
        assert parse(repr(v)) == v
    else:
        with pytest.raises(argparse.ArgumentTypeError):
            parse(repr(v))


def _raising(exc: BaseException) -> int:
    raise exc


@pytest.mark.parametrize(('exc', 'message'), [
    (FileNotFoundError(2, 'No such file or directory', '/nonexistent_dir/x.yaml'),
     '/nonexistent_dir/x.yaml: No such file or directory'),
    (IsADirectoryError(21, 'Is a directory', '/tmp'), '/tmp: Is a directory'),
    (PermissionError(13, 'Permission denied', 'a', None, 'b'), 'a -> b: Permission denied'),
    (BrokenPipeError(32, 'Broken pipe'), 'Broken pipe'),
    (ValueError('first line\n  second line'), 'first line second line'),
    (WorldError('world file w.yaml: obstacles[0].x: expected a number'),
     'world file w.yaml: obstacles[0].x: expected a number'),
    (ParamError('max_speed_mps: must be finite, got nan'), 'max_speed_mps: must be finite'),
    (UnicodeDecodeError('utf-8', b'\x89', 0, 1, 'invalid start byte'), "can't decode byte 0x89"),
    (json.JSONDecodeError('Expecting value', '\x00', 0), 'Expecting value'),
    (ValueError(), 'ValueError'),
    (ValueError('x' * 10_000), 'x' * 400),
])
def test_guard_turns_bad_input_into_one_line_and_status_2(
        exc: BaseException, message: str, capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.guard_main('tool')(_raising)(exc) == 2
    err = capsys.readouterr().err
    assert err.startswith('tool: ') and message in err
    assert err.count('\n') == 1 and len(err) <= len('tool: ') + cli.MAX_MESSAGE_CHARS + 1


def test_guard_passes_the_status_and_argparse_exits_through(
        capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.guard_main('tool')(lambda: 1)() == 1
    with pytest.raises(SystemExit) as exit_:
        cli.guard_main('tool')(_parser().parse_args)(['--n', '0'])
    assert exit_.value.code == 2 and capsys.readouterr().err.count('\n') == 1


def test_guard_interrupted_is_130(capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.guard_main('tool')(_raising)(KeyboardInterrupt()) == 130
    assert capsys.readouterr().err == 'tool: interrupted\n'


class _DeviceError(Exception):
    pass


def test_guard_takes_extra_types_and_lets_bugs_raise(capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.guard_main('tool', _DeviceError)(_raising)(_DeviceError('no decoder')) == 2
    assert capsys.readouterr().err == 'tool: no decoder\n'
    for bug in (KeyError('x'), TypeError('bad operand'), AttributeError('no attribute'),
                _DeviceError('not declared here')):
        with pytest.raises(type(bug)):
            cli.guard_main('tool')(_raising)(bug)
    assert capsys.readouterr().err == ''


GUARDED = '''
import sys
from apf_common import cli

@cli.guard_main('tool')
def main() -> int:
    print('x' * 100_000)
    return 0

sys.exit(main())
'''


def test_unwritable_stdout_is_one_line_not_a_second_error_at_exit() -> None:
    with open('/dev/full', 'w') as full:
        res = subprocess.run([sys.executable, '-c', GUARDED], stdout=full, stderr=subprocess.PIPE,
                             text=True, timeout=30, check=False)
    assert res.returncode == 2
    assert res.stderr == 'tool: No space left on device\n'
