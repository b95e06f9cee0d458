"""Command line: ``python -m apf_bag record|play|info`` (also installed as ``apf_bag``).

The options follow ``ros2 bag``; see ``src/apf_bag/README.md``. A problem with the bag or the
arguments is reported as one line on stderr with exit status 1, never as a traceback.
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from collections.abc import Sequence
from pathlib import Path

from apf_common import yamlio

from .core import NS_PER_S, QosOverride, SplitPolicy, parse_qos_overrides, parse_remap
from .errors import BagError, InvalidArgumentError
from .info import format_summary, summarize
from .play import PlayOptions, run_play
from .record import RecordOptions, run_record


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog='apf_bag', description='Record, play and inspect rosbag2 bags '
                                '(sqlite3 and MCAP) without the ros2 CLI.')
    sub = p.add_subparsers(dest='verb', required=True)

    r = sub.add_parser('record', help='record topics from the ROS graph into a bag')
    r.add_argument('topics_pos', nargs='*', metavar='TOPIC', help='topics to record')
    r.add_argument('-o', '--output', type=Path, help='bag directory to create '
                   '(default: rosbag2_YYYY_MM_DD-HH_MM_SS)')
    r.add_argument('-t', '--topics', nargs='+', default=[], metavar='TOPIC',
                   help='topics to record (alternative to the positional list)')
    r.add_argument('-a', '--all', action='store_true', help='record every topic on the graph')
    r.add_argument('-x', '--exclude-regex', help='do not record topics matching this regex')
    r.add_argument('--include-hidden-topics', action='store_true',
                   help='also record hidden topics (a name component starting with _)')
    r.add_argument('-s', '--storage', choices=('mcap', 'sqlite3'), default='mcap')
    r.add_argument('--storage-preset-profile', choices=('none', 'zstd_fast', 'zstd_small'),
                   default='none', help='MCAP only: zstd-compress the chunks (as ros2 bag)')
    r.add_argument('-b', '--max-bag-size', type=int, default=0, metavar='BYTES',
                   help='start a new storage file after this many bytes (0 = never)')
    r.add_argument('-d', '--max-bag-duration', type=float, default=0.0, metavar='S',
                   help='start a new storage file after this many seconds (0 = never)')
    r.add_argument('--polling-interval', type=float, default=0.1, metavar='S',
                   help='how often the graph is scanned for new topics [s] (default 0.1)')
    r.add_argument('--qos-depth', type=int, default=100,
                   help='queue depth of the recording subscriptions (default 100)')
    r.add_argument('--qos-profile-overrides-path', type=Path, metavar='YAML',
                   help='per-topic subscription QoS (history, depth, reliability, durability)')

    pl = sub.add_parser('play', help='publish the messages of a bag')
    pl.add_argument('bag', type=Path, help='bag directory, or a .mcap/.db3 file')
    pl.add_argument('-r', '--rate', type=float, default=1.0,
                    help='playback rate (default 1.0); 0 = as fast as possible')
    pl.add_argument('--fast', action='store_true', help='as fast as possible (same as --rate 0)')
    pl.add_argument('-l', '--loop', action='store_true', help='play again and again')
    pl.add_argument('--topics', nargs='+', metavar='TOPIC', help='only these topics')
    pl.add_argument('-m', '--remap', nargs='+', default=[], metavar='FROM:=TO',
                    help='publish recorded topic FROM on TO')
    pl.add_argument('--start-offset', type=float, default=0.0, metavar='S',
                    help='skip this many seconds at the start of the bag')
    pl.add_argument('--clock', nargs='?', type=float, const=40.0, default=0.0, metavar='HZ',
                    help='publish /clock with the bag time (default 40 Hz when given)')
    pl.add_argument('-d', '--delay', type=float, default=0.0, metavar='S',
                    help='wait this long after creating the publishers')
    pl.add_argument('--qos-profile-overrides-path', type=Path, metavar='YAML',
                    help='per-topic publisher QoS (history, depth, reliability, durability)')
    pl.add_argument('--wait-for-subscribers', type=float, default=0.0, metavar='S',
                    help='wait up to S seconds until every topic has a subscriber')

    i = sub.add_parser('info', help='print what a bag holds')
    i.add_argument('bag', type=Path, help='bag directory, or a .mcap/.db3 file')
    return p


def _overrides(path: Path | None) -> dict[str, QosOverride]:
    if path is None:
        return {}
    try:
        doc = yamlio.load(path, what='QoS overrides')
    except yamlio.YamlError as exc:
        raise InvalidArgumentError(str(exc)) from None
    return parse_qos_overrides(doc, str(path))


def _record(ns: argparse.Namespace, ros_args: list[str]) -> int:
    topics = list(ns.topics_pos) + list(ns.topics)
    if not ns.all and not topics:
        raise InvalidArgumentError('nothing to record: name topics or pass --all')
    if ns.max_bag_size < 0 or ns.max_bag_duration < 0:
        raise InvalidArgumentError('--max-bag-size and --max-bag-duration must be >= 0')
    if ns.polling_interval <= 0 or ns.qos_depth < 1:
        raise InvalidArgumentError('--polling-interval must be > 0 and --qos-depth >= 1')
    if ns.output is None:
        ns.output = Path(time.strftime('rosbag2_%Y_%m_%d-%H_%M_%S'))
    opts = RecordOptions(
        out=ns.output, topics=None if ns.all else tuple(topics), exclude_regex=ns.exclude_regex,
        include_hidden=ns.include_hidden_topics, storage=ns.storage,
        split=SplitPolicy(ns.max_bag_size, round(ns.max_bag_duration * NS_PER_S)),
        discovery_period_s=ns.polling_interval, qos_depth=ns.qos_depth,
        compress=ns.storage_preset_profile != 'none',
        qos_overrides=_overrides(ns.qos_profile_overrides_path))
    return run_record(opts, ros_args)


def _play(ns: argparse.Namespace, ros_args: list[str]) -> int:
    rate = 0.0 if ns.fast else ns.rate
    if rate < 0 or ns.start_offset < 0 or ns.clock < 0 or ns.delay < 0:
        raise InvalidArgumentError('--rate, --start-offset, --clock and --delay must be >= 0')
    opts = PlayOptions(
        bag=ns.bag, rate=rate, loop=ns.loop, topics=tuple(ns.topics) if ns.topics else None,
        remaps=dict(parse_remap(r) for r in ns.remap), start_offset_s=ns.start_offset,
        clock_hz=ns.clock, delay_s=ns.delay, wait_for_subscribers_s=ns.wait_for_subscribers,
        qos_overrides=_overrides(ns.qos_profile_overrides_path))
    return run_play(opts, ros_args)


def _info(ns: argparse.Namespace) -> int:
    print(format_summary(summarize(ns.bag)))
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; returns the exit status (0 ok, 1 bag/argument problem, 2 usage)."""
    args = list(sys.argv[1:] if argv is None else argv)
    # Arguments after --ros-args belong to rclpy (e.g. -p use_sim_time:=true).
    ros_args: list[str] = []
    if '--ros-args' in args:
        k = args.index('--ros-args')
        args, ros_args = args[:k], args[k:]
    ns = _parser().parse_args(args)
    try:
        if ns.verb == 'record':
            return _record(ns, ['apf_bag', *ros_args])
        if ns.verb == 'play':
            return _play(ns, ['apf_bag', *ros_args])
        return _info(ns)
    except BagError as exc:
        print(f'apf_bag {ns.verb}: error: {exc}', file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:  # e.g. `apf_bag info BAG | head`: the reader went away
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 1
    except OSError as exc:  # a disk or file-system error while reading (EIO, a vanished file)
        print(f'apf_bag {ns.verb}: error: {exc.filename or ""}: {exc.strerror or exc}',
              file=sys.stderr)
        return 1


if __name__ == '__main__':
    sys.exit(main())
