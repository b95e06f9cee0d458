"""The scenario CLI: simulate a scenario file with one or more force models (open loop).

Which simulation is which: this CLI runs the *open-loop paper simulator*
(:mod:`apf_planner_ros.core.simulator`: a point robot that moves along the navigator's
direction, the paper's fixed step or the kinematic model, no camera, no ROS);
:mod:`apf_planner_ros.planner.sim_loop` is the *closed-loop planner simulator* (the planner's
``Controller`` with the simulated camera view, latency and the motion model); the launched
simulation (fake camera, detector, planner, driver, mock MCU) is ``apf_bringup``'s ``sim``.

Usage::

    python -m apf_planner_ros.sim SCENARIO.yaml --method M [--method M2 ...] [--set key=value ...]
        [--json] [--plot out.png] [--field out.png] [--rotate DEG]

``--method all`` runs every model. ``--set`` overrides any ``params`` or ``sim`` key (the value is
strict YAML: ``--set xi=1e-3``). Exit status: 0 when the run(s) finished (whatever their status),
2 for a bad scenario, argument or output file, with a one-line ``error:`` on stderr. The scenario
file is bounded (see :mod:`apf_planner_ros.core.scenario`); ``--json`` is strict JSON (a value
that is not finite is ``null``).
"""
from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Sequence
from typing import Any

from apf_common.jsonio import json_safe

from apf_common import cli, yamlio

from .core.api import Method
from .core.scenario import ScenarioError, load_scenario, rotated, with_overrides
from .core.simulator import SimResult, simulate

MAX_SET_CHARS = 1000  # one --set value [characters]


def _parse_set(items: Sequence[str]) -> dict[str, Any]:
    overrides: dict[str, Any] = {}
    for item in items:
        key, sep, value = item.partition('=')
        if not sep or not key:
            raise ScenarioError(f'--set {item[:60]!r}: expected key=value')
        if len(value) > MAX_SET_CHARS:
            raise ScenarioError(f'--set {key.strip()}: value longer than {MAX_SET_CHARS} '
                                'characters')
        try:
            overrides[key.strip()] = yamlio.loads(value, f'--set {key.strip()}')
        except yamlio.YamlError as exc:
            raise ScenarioError(str(exc)) from None
    return overrides


def _methods(names: Sequence[str] | None) -> list[Method]:
    if not names:
        return [Method.ROBUST]
    if 'all' in names:
        return list(Method)
    out = []
    for name in names:
        try:
            out.append(Method(name))
        except ValueError:
            known = ', '.join(m.value for m in Method)
            raise ScenarioError(f'--method {name}: unknown (known: {known}, all)') from None
    return out


def _table(results: Sequence[SimResult]) -> str:
    head = (f'{"method":<10} {"status":<14} {"steps":>6} {"length":>9} {"smooth":>8} '
            f'{"min_clear":>9} {"final_d":>8} {"osc":>4} {"rec":>3} {"ms":>7}')
    lines = [head, '-' * len(head)]
    for r in results:
        clear = 'inf' if math.isinf(r.min_clearance) else f'{r.min_clearance:.3f}'
        lines.append(f'{r.method:<10} {r.status.value:<14} {r.steps:>6} {r.path_length:>9.3f} '
                     f'{r.smoothness:>8.4f} {clear:>9} {r.final_distance:>8.3f} '
                     f'{r.oscillation_count:>4} {r.recoveries:>3} {r.elapsed_ms:>7.1f}')
    return '\n'.join(lines)


@cli.guard_main('python -m apf_planner_ros.sim')
def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; returns the exit status."""
    parser = cli.Parser(prog='python -m apf_planner_ros.sim', description=__doc__,
                        formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('scenario', help='scenario YAML file')
    parser.add_argument('--method', action='append', help='force model, repeatable, or "all"')
    parser.add_argument('--set', action='append', default=[], metavar='KEY=VALUE',
                        help='override a params or sim key, repeatable')
    parser.add_argument('--json', action='store_true', help='print a JSON list instead of a table')
    parser.add_argument('--plot', metavar='PNG', help='write the paths figure')
    parser.add_argument('--field', metavar='PNG', help='write the repulsive field surfaces')
    parser.add_argument('--rotate', type=float, default=0.0, metavar='DEG',
                        help='rotate the scene about the start first')
    args = parser.parse_args(argv)
    try:
        methods = _methods(args.method)
        if not math.isfinite(args.rotate):
            raise ScenarioError(f'--rotate {args.rotate}: expected a finite angle in degrees')
        scenario = with_overrides(load_scenario(args.scenario), _parse_set(args.set))
    except ScenarioError as exc:
        print(f'error: {exc}', file=sys.stderr)
        return 2
    if args.rotate:
        scenario = rotated(scenario, math.radians(args.rotate % 360.0))
    results = [simulate(m, scenario.start, scenario.goal, scenario.obstacles, scenario.params,
                        config=scenario.sim) for m in methods]
    if args.json:
        print(json.dumps(json_safe([r.summary() for r in results]), indent=1, allow_nan=False))
    else:
        print(f'{scenario.name}: start {scenario.start.tolist()} goal {scenario.goal.tolist()} '
              f'{len(scenario.obstacles)} obstacle(s), mode {scenario.sim.mode}')
        print(_table(results))
    if args.plot or args.field:
        from .core import plots  # noqa: PLC0415 (matplotlib only when a figure is asked for)

        for option, path, draw in (
                ('--plot', args.plot, lambda p: plots.plot_paths(scenario, results, p)),
                ('--field', args.field, lambda p: plots.plot_fields(scenario, methods, p))):
            if not path:
                continue
            try:
                draw(path)
            except (OSError, ValueError) as exc:   # unwritable path, unknown image format
                print(f'error: {option} {path}: {exc}'.splitlines()[0], file=sys.stderr)
                return 2
    return 0


if __name__ == '__main__':
    sys.exit(main())
