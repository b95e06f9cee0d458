"""The live page in a real headless browser (Debian's chromium via Playwright) during a mission.

``sim.launch.yaml view:=true``: the page shows the planner going to REACHED, the robot drawn at a
moving position, the camera image updating; its Pause button stops the robot (the planner says
paused, the mock MCU's wheels stop) and Resume drives it on. When view_node goes away and comes
back, the page reconnects by itself. A screenshot goes to ``artifacts/view/``.
"""
from __future__ import annotations

import math
import signal
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from procs import missing
from sim_stack import REPO, SimStack, wheels_at_rest
from view_clients import chromium, chromium_path, free_port, port_open

ARTIFACTS = REPO / 'artifacts' / 'view'
VIEW_NODE = REPO / 'install' / 'apf_view' / 'lib' / 'apf_view' / 'view_node'
VIEW_YAML = REPO / 'install' / 'apf_view' / 'share' / 'apf_view' / 'config' / 'view.yaml'


@pytest.fixture
def browser(tmp_path: Path) -> Iterator[Any]:
    """Debian's chromium (Playwright, new empty profile)."""
    if chromium_path() is None:
        missing('Debian chromium is not installed: run tools/ensure_chromium.sh as root')
    with chromium(tmp_path / 'chromium-profile') as ctx:
        yield ctx


def _view(page: Any) -> dict[str, Any]:
    return dict(page.evaluate('() => ({connected: window.apfView.connected, '
                              'connects: window.apfView.connects, frames: window.apfView.frames,'
                              ' robotPx: window.apfView.robotPx, state: window.apfView.last && '
                              'window.apfView.last.status && window.apfView.last.status.'
                              'state_name, detail: document.getElementById("detail").'
                              'textContent, seen: window.apfView.statesSeen})'))


def _wait(page: Any, cond: Any, timeout_s: float, what: str,
          logs: Any = lambda: '') -> dict[str, Any]:
    """Poll the page's view until ``cond(view)``; fail naming ``what``, the view and ``logs()``."""
    deadline = page.evaluate('() => Date.now()') + timeout_s * 1000.0
    v = _view(page)
    while not cond(v):
        if page.evaluate('() => Date.now()') > deadline:
            raise AssertionError(f'timed out after {timeout_s} s waiting for {what}; page: {v}'
                                 f'\n{logs()}')
        page.wait_for_timeout(100)
        v = _view(page)
    return v


def _robot_pixel_is_drawn(page: Any) -> bool:
    """The canvas pixel at the robot's drawn position has the robot's colour (#3366ff)."""
    rgba = page.evaluate("""() => {
        const cv = document.getElementById('topview');
        const [x, y] = window.apfView.robotPx;
        const px = cv.getContext('2d').getImageData(Math.round(x), Math.round(y), 1, 1);
        return Array.from(px.data);
    }""")
    return abs(rgba[0] - 0x33) < 40 and abs(rgba[1] - 0x66) < 40 and rgba[2] > 200


def test_live_page_in_chromium_during_a_mission(procs, tmp_path: Path, browser: Any) -> None:
    fox_port, page_port = free_port(), free_port()
    stack = SimStack.launch(procs, tmp_path, 'fig10', extra_args=[
        'view:=true', f'foxglove_port:={fox_port}', f'view_port:={page_port}'], processes=6)
    page = browser.new_page()
    errors: list[str] = []
    page.on('pageerror', lambda e: errors.append(str(e)))
    procs.wait_for(lambda: port_open(page_port), 20.0, 'the page server to listen')
    page.goto(f'http://127.0.0.1:{page_port}/')
    # MOVING (from /apf/status) can arrive before the first pose is drawn: wait for both.
    v = _wait(page, lambda v: v['connected'] and v['state'] == 'MOVING' and
              v['robotPx'] is not None, 40.0, 'the page to show MOVING and draw the robot')
    start_px = v['robotPx']
    assert _robot_pixel_is_drawn(page)
    frames0 = v['frames']
    _wait(page, lambda v: v['frames'] >= frames0 + 3, 10.0, 'three new camera frames')
    assert page.evaluate("() => document.getElementById('image').naturalWidth") == 640
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    page.screenshot(path=str(ARTIFACTS / 'page_moving.png'), full_page=True)

    # Pause: the planner says paused, the wheels stop, the drawn robot stops.
    page.click('#btn-pause')
    page.wait_for_function("() => document.getElementById('result').dataset.ok === 'true'",
                           timeout=10_000)
    assert 'pause' in page.text_content('#result')
    v = _wait(page, lambda v: 'paused' in v['detail'], 10.0, 'the planner to say paused')
    assert v['state'] == 'STOPPED'
    procs.wait_for(lambda: bool(stack.mcu_states()) and wheels_at_rest(stack.mcu_states()[-1]),
                   5.0, 'the wheels to stop after pause')
    paused_px = _wait(page, lambda v: True, 1.0, '')['robotPx']
    page.wait_for_timeout(1000)   # a stopped robot: one second later it is drawn where it was
    still_px = _view(page)['robotPx']
    assert math.dist(paused_px, still_px) < 1.0, (paused_px, still_px)

    # Resume: moving again, and on to the target.
    page.click('#btn-resume')
    _wait(page, lambda v: v['state'] == 'MOVING', 10.0, 'MOVING after resume')
    _wait(page, lambda v: math.dist(v['robotPx'], still_px) > 3.0, 10.0,
          'the drawn robot to move after resume')
    v = _wait(page, lambda v: v['state'] == 'REACHED', 60.0, 'the page to show REACHED',
              procs.dump)
    assert math.dist(v['robotPx'], start_px) > 40.0, 'the drawn robot barely moved'
    assert _robot_pixel_is_drawn(page)
    assert 'REACHED' in page.text_content('#state')
    seen = v['seen'][v['seen'].index('MOVING'):]     # as the page listed them
    assert 'STOPPED' in seen and 'MOVING' in seen[seen.index('STOPPED'):], seen
    assert seen[-1] == 'REACHED', seen
    page.screenshot(path=str(ARTIFACTS / 'page_reached.png'), full_page=True)

    # view_node goes away: the page says so; a new one comes up: the page reconnects itself.
    stack.kill('view_node', signal.SIGTERM)
    _wait(page, lambda v: not v['connected'], 10.0, 'the page to notice the lost connection',
          procs.dump)
    procs.wait_for(lambda: 'process view_node' in procs.log(stack.runner), 10.0,
                   'view_node to exit')
    assert page.get_attribute('#conn', 'data-state') in ('disconnected', 'connecting')
    procs.start([VIEW_NODE, '--ros-args', '--params-file', VIEW_YAML,
                 '-p', f'page_port:={page_port}', '-p', f'foxglove_port:={fox_port}'],
                'view_node_again')
    v = _wait(page, lambda v: v['connected'] and v['connects'] == 2 and v['state'] == 'REACHED',
              30.0, 'the page to reconnect and show the state again')
    assert not errors, errors
