"""``robot_container``: the robot-side nodes in one process, on one executor.

The Python analogue of a ROS 2 component container: ``detector_node``, ``planner_node`` and
``driver_node`` (by default; ``--nodes`` chooses) are created in one process and spun by one
executor (:func:`apf_common.node.run_nodes` with several factories; rclpy's EventsExecutor by
default, ``--executor single`` for the SingleThreadedExecutor). Topics, node names and
parameters are those of the separate processes, so nothing else changes; the launch files start
it with ``container:=true``::

    robot_container [--nodes detector,planner,driver] [--param NODE:NAME:=VALUE ...]
        --ros-args --params-file detector.yaml --params-file planner.yaml ... [-r __ns:=/robot1]

Parameters: node-name-keyed params files (``detector_node:``, ``/**/planner_node:``), exactly as
for the separate processes. A ``-p name:=value`` would reach every node of the process (and be
refused by those that do not declare it), and rcl's node-prefixed ``-p node:name:=value`` does
not match a node in a namespace; so ``--param NODE:NAME:=VALUE`` sets one node's parameter (it
is written to a ``/**/NODE`` params file given after the others, so it wins as ``-p`` would).
Exit codes: those of ``run_nodes`` (0, 1 a node could not start, 2 invalid configuration).
"""
from __future__ import annotations

import argparse
import sys
import tempfile
from collections.abc import Callable, Sequence
from pathlib import Path

import yaml
from apf_base_driver.driver_node import DriverNode
from apf_common.node import EXIT_CONFIG, run_nodes
from apf_common.yamlio import YamlError, loads
from apf_planner_ros.planner_node import PlannerNode
from apf_vision.camera_node import CameraNode
from apf_vision.detector_node import DetectorNode
from rclpy.node import Node

# The node classes are the factories (apf_common.node.run_nodes: the class creates the node).
FACTORIES: dict[str, Callable[[], Node]] = {
    'camera': CameraNode, 'detector': DetectorNode, 'planner': PlannerNode, 'driver': DriverNode}
NODES = tuple(FACTORIES)
DEFAULT_NODES = ('detector', 'planner', 'driver')


class UsageError(ValueError):
    """A command-line argument of the container is malformed (the message says which)."""


def parse_node_params(words: Sequence[str]) -> dict[str, dict[str, object]]:
    """``NODE:NAME:=VALUE`` words → {node: {name: value}}; values are YAML, as with ``-p``.

    Raises:
        UsageError: a word is not ``NODE:NAME:=VALUE``, or its value is not valid YAML.
    """
    out: dict[str, dict[str, object]] = {}
    for w in words:
        target, sep, text = w.partition(':=')
        node, colon, name = target.partition(':')
        if not sep or not colon or not node or not name:
            raise UsageError(f'--param expects NODE:NAME:=VALUE (e.g. planner_node:method:=sun), '
                             f'got {w!r}')
        try:
            value = loads(text, f'--param {target}') if text else ''
        except YamlError as exc:
            raise UsageError(str(exc)) from None
        out.setdefault(node, {})[name] = value
    return out


def params_file(params: dict[str, dict[str, object]], directory: Path) -> Path:
    """A params file with one ``/**/NODE`` section per node (matches under any namespace)."""
    path = directory / 'robot_container_params.yaml'
    doc = {f'/**/{node}': {'ros__parameters': values} for node, values in params.items()}
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


def split_ros_args(argv: Sequence[str]) -> tuple[list[str], list[str]]:
    """(the container's own arguments, the ROS arguments from ``--ros-args`` on)."""
    words = list(argv)
    if '--ros-args' in words:
        i = words.index('--ros-args')
        return words[:i], words[i:]
    return words, []


def main(argv: Sequence[str] | None = None) -> None:
    """Console script ``robot_container``."""
    own, ros = split_ros_args(sys.argv[1:] if argv is None else argv)
    ap = argparse.ArgumentParser(prog='robot_container', description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--nodes', default=','.join(DEFAULT_NODES),
                    help=f'comma-separated, from {", ".join(NODES)} '
                         f'(default {",".join(DEFAULT_NODES)})')
    ap.add_argument('--param', action='append', default=[], metavar='NODE:NAME:=VALUE',
                    help='one node\'s parameter (repeatable)')
    ap.add_argument('--executor', choices=('events', 'single'), default='events',
                    help="rclpy's EventsExecutor (C++ event queue, the default) or the "
                         'SingleThreadedExecutor')
    ns = ap.parse_args(own)
    kinds = [k.strip() for k in ns.nodes.split(',') if k.strip()]
    bad = [k for k in kinds if k not in NODES]
    if bad or not kinds or len(set(kinds)) != len(kinds):
        ap.error(f'--nodes: each of {", ".join(NODES)} at most once, got {ns.nodes!r}')
    try:
        node_params = parse_node_params(ns.param)
    except UsageError as exc:
        print(f'robot_container: {exc}', file=sys.stderr)
        raise SystemExit(EXIT_CONFIG) from None
    with tempfile.TemporaryDirectory(prefix='apf-container-') as tmp:
        if node_params:
            extra = ['--params-file', str(params_file(node_params, Path(tmp)))]
            ros = [*ros, *extra] if ros else ['--ros-args', *extra]
        factories = [FACTORIES[k] for k in kinds]
        code = run_nodes(factories, 'robot_container', [sys.argv[0], *ros],
                         events_executor=ns.executor == 'events')
    if code:
        raise SystemExit(code)


if __name__ == '__main__':
    main()
