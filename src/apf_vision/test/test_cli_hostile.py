"""Hostile input to every apf_vision command-line tool: one line on stderr, exit 2, no traceback.

Each case is refused before any work starts (no benchmark or mission runs), as a separate
process, the way a user sees it.
"""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest


def run_refused(module: str, args: list[str], cwd: Path) -> str:
    """Run ``python -m module args``; assert exit 2, one stderr line, no traceback, no output."""
    res = subprocess.run([sys.executable, '-m', module, *args], capture_output=True, text=True,
                         timeout=60, check=False, cwd=cwd)
    both = res.stdout + res.stderr
    assert 'Traceback' not in both, both
    assert res.returncode == 2, both
    lines = res.stderr.splitlines()
    assert len(lines) == 1 and lines[0].strip(), res.stderr
    assert res.stdout == ''
    return res.stderr


@pytest.fixture(scope='module')
def files(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    d = tmp_path_factory.mktemp('hostile')
    img = np.full((120, 160, 3), 90, np.uint8)
    cv2.circle(img, (50, 60), 20, (0, 0, 230), -1)     # red target
    cv2.circle(img, (110, 60), 20, (0, 200, 0), -1)    # green obstacle
    ok, png = cv2.imencode('.png', img)
    assert ok
    out = {'dir': d, 'binary': d / 'binary.bin', 'image': d / 'scene.png',
           'truncated': d / 'truncated.png', 'empty': d / 'empty.png', 'text': d / 'text.yaml'}
    out['binary'].write_bytes(bytes(range(256)) * 16)
    out['image'].write_bytes(png.tobytes())
    out['truncated'].write_bytes(png.tobytes()[:len(png) // 2])
    out['empty'].write_bytes(b'')
    out['text'].write_text('just: [text\n')
    return out


TUNE = [
    (['{dir}/missing.png'], 'missing.png: No such file or directory'),
    (['{dir}'], 'Is a directory'),
    (['{binary}'], 'not an image file'),
    (['{truncated}'], 'not an image file'),
    (['{empty}'], 'not an image file'),
    (['{text}'], 'not an image file'),
    (['{image}', '--out', '/nonexistent_dir/x.yaml'], "directory '/nonexistent_dir' does not"),
    (['{image}', '--out', '/proc/x/y.yaml'], "directory '/proc/x' does not exist"),
    (['{image}', '--out', '/proc/y.yaml'], '/proc/y.yaml: '),  # refused by the kernel
    (['{image}', '--out', '{dir}'], 'is a directory, not a file'),
    (['{image}', '--out', '{dir}/o.yaml', '--preview', '{dir}/p.xyz'], 'cannot write .xyz'),
    (['{image}', '--red-roi', '1,2,3'], 'ROI must be X,Y,W,H'),
    (['{image}', '--green-roi=-5,0,10,10'], 'ROI must be X,Y,W,H'),
    (['{image}', '--green-roi', 'a,b,c,d'], 'ROI must be X,Y,W,H'),
    (['{image}', '--bogus'], 'unrecognized arguments: --bogus'),
    ([], 'the following arguments are required: image'),
]

PIXEL_TO_FLOOR = [
    ([], 'give U,V pixels or --click IMAGE'),
    (['nan,1'], 'pixel must be finite numbers'),
    (['1,inf'], 'pixel must be finite numbers'),
    (['1,2,3'], 'pixel must be U,V'),
    (['320,240', '--camera-height-m=-1'], '--camera-height-m: -1 outside 0..10'),
    (['320,240', '--camera-height-m', '0'], 'camera height must be in (0, 10]'),
    (['320,240', '--camera-pitch-rad', 'nan'], 'must be a finite number'),
    (['320,240', '--camera-x-m', '1e308'], '--camera-x-m: 1e+308 outside -10..10'),
    (['320,240', '--camera-info', '{dir}/missing.yaml'], 'cannot read camera info'),
    (['320,240', '--camera-info', '{binary}'], 'is not text'),
    (['320,240', '--camera-info', '{dir}'], 'Is a directory'),
    (['--click', '{dir}/missing.png'], 'No such file or directory'),
    (['--click', '{binary}'], 'not an image file'),
    (['--click', '{dir}'], 'Is a directory'),
    (['320,240', '--bogus'], 'unrecognized arguments'),
]

BENCH = [
    (['--fuzz=-1'], '--fuzz: -1 outside 0..1000000'),
    (['--fuzz', '1e3'], "expected an integer in 0..1000000, got '1e3'"),
    (['--fuzz', '10000000000'], '--fuzz: 10000000000 outside'),
    (['--fuzz', 'nan'], "got 'nan'"),
    (['--bogus'], 'unrecognized arguments: --bogus'),
]

BENCH_MISSION = [
    (['--runs', '0'], '--runs: 0 outside 1..100'),
    (['--runs', '1000000'], '--runs: 1000000 outside 1..100'),
    (['--windows=-1'], '--windows: -1 outside 1..100'),
    (['--window-s', 'nan'], 'must be a finite number'),
    (['--warmup-s', 'inf'], 'must be a finite number'),
    (['--window-s', '0'], '--window-s: 0 outside 0.1..600'),
    (['--world', '{binary}'], 'binary content'),
    (['--world', '{text}'], 'not valid YAML'),
    (['--world', '{dir}'], 'world file'),
    (['--world', '{dir}/missing.yaml'], 'does not exist'),
    (['--world', 'no_such_world'], "unknown world 'no_such_world'"),
    (['--world', ''], '--world: must not be empty'),
    (['--profile', '/proc/x/prof'], '--profile'),  # py-spy missing, or the directory
    (['--bogus'], 'unrecognized arguments: --bogus'),
]


@pytest.mark.parametrize(('module', 'args', 'match'), [
    *[('apf_vision.tune', a, m) for a, m in TUNE],
    *[('apf_vision.pixel_to_floor', a, m) for a, m in PIXEL_TO_FLOOR],
    *[('apf_vision.bench', a, m) for a, m in BENCH],
    *[('apf_vision.bench_mission', a, m) for a, m in BENCH_MISSION],
])
def test_vision_tool_refuses_hostile_input_in_one_line(
        module: str, args: list[str], match: str, files: dict[str, Path]) -> None:
    err = run_refused(module, [a.format(**files) for a in args], files['dir'])
    assert match.format(**files) in err
    assert err.startswith(f'python -m {module}: ')


def test_tune_still_tunes_and_too_little_colour_is_status_1(files: dict[str, Path]) -> None:
    out = files['dir'] / 'params.yaml'
    res = subprocess.run([sys.executable, '-m', 'apf_vision.tune', str(files['image']), '--out',
                          str(out), '--preview', str(files['dir'] / 'preview.png')],
                         capture_output=True, text=True, timeout=60, check=False)
    assert res.returncode == 0 and res.stderr == '' and out.is_file()
    grey = files['dir'] / 'grey.png'
    cv2.imwrite(str(grey), np.full((64, 64, 3), 128, np.uint8))
    res = subprocess.run([sys.executable, '-m', 'apf_vision.tune', str(grey), '--out', str(out)],
                         capture_output=True, text=True, timeout=60, check=False)
    assert res.returncode == 1 and 'red pixels found' in res.stderr
    assert res.stderr.count('\n') == 1 and 'Traceback' not in res.stderr
