"""With ``view_token`` set, a button request without it is refused and the robot does not move.

The launched simulation runs with ``view:=true view_token:=...``. The planner is paused with the
token; a resume without the token (or with a wrong one) is refused, and over the following two
seconds the wheels stay at rest and the planner stays paused; an e-stop without the token latches
nothing. With the token, resume drives the robot again. In the browser, a page opened without the
token is read-only until the token is typed in.
"""
from __future__ import annotations

import asyncio
import time
from pathlib import Path
from typing import Any

from procs import missing
from sim_stack import SimStack, wheels_at_rest
from view_clients import PageSocket, chromium, chromium_path, free_port, port_open

TOKEN = 'k7-Qv2s9'


def _paused(s: dict[str, Any]) -> bool:
    return bool(s['status']) and 'paused' in s['status']['detail']


def test_requests_without_the_token_are_refused_and_nothing_moves(procs, tmp_path: Path
                                                                  ) -> None:
    page_port = free_port()
    stack = SimStack.launch(procs, tmp_path, 'fig10', extra_args=[
        'view:=true', f'view_token:={TOKEN}', f'view_port:={page_port}',
        f'foxglove_port:={free_port()}'], processes=6)
    procs.wait_for(lambda: port_open(page_port), 20.0, 'the page server to listen')

    async def scenario() -> dict[str, Any]:
        ps = PageSocket(page_port)
        await ps.connect()
        out: dict[str, Any] = {'hello': ps.hello}
        try:
            await ps.state_until(lambda s: bool(s['status'])
                                 and s['status']['state_name'] == 'MOVING', 40.0)
            out['pause'] = await ps.call('pause', TOKEN, rid=1)
            await ps.state_until(_paused, 5.0)
            await asyncio.to_thread(procs.wait_for, lambda: wheels_at_rest(
                stack.mcu_states()[-1]), 5.0, 'the wheels to stop after pause')
            t_refused = time.time()
            out['no_token'] = await ps.call('resume', None, rid=2)
            out['wrong_token'] = await ps.call('resume', TOKEN + 'x', rid=3)
            out['estop_no_token'] = await ps.call('estop', None, rid=4)
            # Two seconds after the refusals: still paused, wheels still at rest, no e-stop.
            states = []
            end = time.monotonic() + 2.0
            while time.monotonic() < end:
                states.append(await ps.state_until(lambda s: True, 2.0))
            out['after'] = states
            out['mcu_after'] = [s for s in stack.mcu_states() if s['t'] >= t_refused]
            out['resume'] = await ps.call('resume', TOKEN, rid=5)
            out['moving'] = await ps.state_until(
                lambda s: s['status']['state_name'] == 'MOVING' and s['base'] is not None
                and max(abs(r) for r in s['base']['rates']) > 200.0, 10.0)
        finally:
            await ps.close()
        return out

    r = asyncio.run(asyncio.wait_for(scenario(), 90.0))
    assert r['hello']['controls'] and r['hello']['token_required']
    assert r['pause']['ok'], r['pause']
    for key in ('no_token', 'wrong_token', 'estop_no_token'):
        assert not r[key]['ok'] and 'token' in r[key]['message'], r[key]
    assert r['after'] and all(_paused(s) for s in r['after'])
    assert all(s['base'] is not None and not s['base']['estop'] for s in r['after'])
    assert all(abs(v) < 1e-6 for s in r['after'] for v in s['base']['rates'])
    assert len(r['mcu_after']) >= 20, 'the mock MCU reports at 20 Hz'
    assert all(wheels_at_rest(s) and not s['estop'] for s in r['mcu_after'])
    assert r['resume']['ok'] and r['moving']['status']['state_name'] == 'MOVING'
    assert 'refused' in procs.log(stack.runner)          # view_node logged each refusal


def test_page_without_the_token_is_read_only_in_the_browser(procs, tmp_path: Path) -> None:
    if chromium_path() is None:
        missing('Debian chromium is not installed: run tools/ensure_chromium.sh as root')
    page_port = free_port()
    SimStack.launch(procs, tmp_path, 'fig10', extra_args=[
        'view:=true', f'view_token:={TOKEN}', f'view_port:={page_port}',
        f'foxglove_port:={free_port()}'], processes=6)
    procs.wait_for(lambda: port_open(page_port), 20.0, 'the page server to listen')
    with chromium(tmp_path / 'profile') as ctx:
        page = ctx.new_page()
        page.goto(f'http://127.0.0.1:{page_port}/')
        page.wait_for_function('() => window.apfView.connected', timeout=20_000)
        assert page.is_visible('#token')
        assert 'token' in page.text_content('#controls-note')
        buttons = ['#btn-pause', '#btn-resume', '#btn-estop', '#btn-clear_estop']
        assert all(page.is_disabled(b) for b in buttons)
        page.fill('#token', TOKEN)
        assert all(page.is_enabled(b) for b in buttons)
        page.goto(f'http://127.0.0.1:{page_port}/?token={TOKEN}')   # the token in the link
        page.wait_for_function('() => window.apfView.connected', timeout=20_000)
        assert page.is_enabled('#btn-pause')
        assert 'token' not in page.url                              # not left in the URL bar
