"""Offline regression: replay the committed sample run through a fresh detector and planner.

The sample bag (src/apf_bag/test/data/sample_run, made by test/scripts/bag_make_sample.py)
holds a closed-loop simulated run: camera images, camera_info and odometry (the inputs) and what
the detector and planner produced from them (/apf/detections, /cmd_vel, /apf/status). Here
``apf_bag play --clock`` feeds the inputs, on the bag's own time, to detector_node and planner_node
(``use_sim_time``), ``apf_bag record`` (also on sim time) records their outputs, and those are
compared with the recorded ones:

- detections: matched by image stamp; at least 90 % of the recorded frames are detected again,
  each with the same objects (kind) at the same place (1 mm, radius 1 mm, confidence 0.01);
- /apf/status: the same state sequence (STOPPED -> MOVING -> REACHED); MOVING within 0.6 s of
  the recorded instant (when the planner first accepts a detection depends on whether the
  odometry for its stamp arrived first: a few frames either way), REACHED within 0.5 s;
- /cmd_vel, from 1 s after both runs began moving: each replayed command against the closest
  recorded one within +-0.15 s of bag time (the planners tick at other instants); 95 % within
  0.03 m/s (each linear axis) and 0.15 rad/s, none off by more than 0.1 m/s.

The same run is also played from old-format copies of the sample, written independently of
apf_bag's writer as the real rosbag2 writes them (``src/apf_bag/test/rosbag2_formats.py``): with
Foxy's version 4 metadata.yaml (QoS as a YAML string with integer policies, no per-file list, no
type hashes, no distro) and as a 3-file split recording (version 5, ``run_0.mcap`` ...
``run_2.mcap``); each must give the same results as the original.
"""
from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import rclpy
import rclpy.context
import yaml
from apf_bag.typedefs import TypeRegistry
from apf_planner_ros.planner.controller import PlannerState
from mcap.reader import make_reader
from rosbags.rosbag2 import Reader

# The replayed commands are compared with the recorded ones in real time (0.15 s tube): CPU load
# from another file beside it shifts them (91 % within tolerance instead of 100 % with a launched
# mission and a browser test beside it), so tools/run_integration.py runs it alone.
APF_RUN_ALONE = True

REPO = Path(__file__).resolve().parents[1]
SAMPLE = REPO / 'src' / 'apf_bag' / 'test' / 'data' / 'sample_run'
INSTALL = REPO / 'install'
BAG = [sys.executable, '-m', 'apf_bag']
OUTPUTS = ['/apf/detections', '/cmd_vel', '/apf/status']
INPUTS = ['/camera/image_raw', '/camera/camera_info', '/odom']
REG = TypeRegistry()
sys.path.insert(0, str(REPO / 'src' / 'apf_bag' / 'test'))
import rosbag2_formats as F  # noqa: E402, N812

REGENERATE = ('if the detector or planner changed on purpose, regenerate the sample: '
              'python test/scripts/bag_make_sample.py ' + str(SAMPLE.relative_to(REPO)))
TUBE_NS = 150_000_000  # commands are compared with the recorded ones within +-0.15 s [ns]
LIN_TOL = 0.03  # [m/s]
ANG_TOL = 0.15  # [rad/s]
START_TOL_S = 0.6  # MOVING may begin this much earlier/later than recorded [s]
START_SETTLE_S = 1.0  # commands are compared from this long after both runs began moving [s]
REACHED_TOL_S = 0.5  # REACHED within this of the recorded instant [s]
# Every state the planner has (the table written out here lacked SEARCHING: a replay that
# searched failed with KeyError 7 instead of saying how its states differ).
STATE_NAMES = {int(s): s.name for s in PlannerState}


def read(bag: Path, topics: list[str]) -> dict[str, list[tuple[int, Any]]]:
    out: dict[str, list[tuple[int, Any]]] = {t: [] for t in topics}
    with Reader(bag) as r:
        conns = [c for c in r.connections if c.topic in topics]
        for c, t, d in r.messages(conns):
            out[c.topic].append((t, REG.typestore.deserialize_cdr(d, REG.ensure(c.msgtype))))
    return out


_POLICY = {'reliable': 1, 'best_effort': 2, 'transient_local': 1, 'volatile': 2,
           'keep_last': 1, 'keep_all': 2, 'unknown': 3, 'automatic': 1}


def foxy_qos(profiles: list[dict[str, Any]]) -> str:
    """A Jazzy QoS list as the YAML string with integer policies rosbag2 wrote before v9."""
    items = [{k: (_POLICY[v] if isinstance(v, str) else v) for k, v in p.items()}
             for p in profiles]
    return yaml.safe_dump(items, sort_keys=False).strip()


def old_format_copy(dst: Path, variant: str) -> Path:
    """The sample re-written by rosbag2_formats: metadata version 4, or a 3-file split (v5)."""
    meta = yaml.safe_load((SAMPLE / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    qos = {t['topic_metadata']['name']: t['topic_metadata']['offered_qos_profiles']
           for t in meta['topics_with_message_count']}
    topics: dict[str, F.Topic] = {}
    with (SAMPLE / 'sample_run_0.mcap').open('rb') as f:  # Foxglove's reader, not apf_bag's
        for schema, channel, message in make_reader(f).iter_messages(log_time_order=True):
            tp = topics.setdefault(channel.topic, F.Topic(
                channel.topic, schema.name, foxy_qos(qos[channel.topic]),
                msgdef=schema.data.decode()))
            tp.messages.append((message.log_time, message.data))
    dst.mkdir()
    order = list(topics.values())
    if variant == 'metadata-v4':
        F.write_mcap(dst / 'run_0.mcap', order)
        F.write_metadata(dst, F.metadata_doc(4, 'mcap', ['run_0.mcap'], order))
    else:
        parts = F.split(order, 3)
        names = [f'run_{i}.mcap' for i in range(3)]
        for name, part in zip(names, parts, strict=True):
            F.write_mcap(dst / name, part)
        F.write_metadata(dst, F.metadata_doc(5, 'mcap', names, order, per_file=parts))
    return dst


def wait_for_graph(procs: Any, domain_id: int) -> None:
    """Wait until the graph shows detector -> planner wired (else early detections are lost).

    The player waits for its own subscribers; this covers the link between the two nodes, which
    must be up before the first image is played.
    """
    context = rclpy.context.Context()
    rclpy.init(context=context, domain_id=domain_id)
    node = rclpy.create_node('regression_graph_probe', context=context)
    try:
        procs.wait_for(lambda: node.count_publishers('/apf/detections') >= 1
                       and node.count_subscribers('/apf/detections') >= 2  # planner + recorder
                       and node.count_subscribers('/camera/image_raw') >= 1
                       and node.count_subscribers('/odom') >= 1
                       and node.count_subscribers('/clock') >= 2, 60,
                       'detector and planner on the graph')
    finally:
        node.destroy_node()
        rclpy.shutdown(context=context)


def stamp_ns(msg: Any) -> int:
    return int(msg.header.stamp.sec) * 10**9 + int(msg.header.stamp.nanosec)


def transitions(status: list[tuple[int, Any]]) -> list[tuple[str, int]]:
    seq: list[tuple[str, int]] = []
    for t, m in status:
        name = STATE_NAMES[int(m.state)]
        if not seq or seq[-1][0] != name:
            seq.append((name, t))
    return seq


BUILT = (INSTALL / 'apf_vision' / 'lib' / 'apf_vision' / 'detector_node').exists()


def replay(procs: Any, ros_env: dict[str, str], source: Path, out: Path, method: str) -> dict[
        str, list[tuple[int, Any]]]:
    """Play ``source``'s inputs through a fresh detector and planner; their outputs, recorded."""
    sim = ['--ros-args', '-p', 'use_sim_time:=true']
    rec = procs.start([*BAG, 'record', '-o', out, *OUTPUTS, *sim], 'recorder')
    nodes = [procs.start([INSTALL / 'apf_vision' / 'lib' / 'apf_vision' / 'detector_node', *sim],
                         'detector'),
             procs.start([INSTALL / 'apf_planner_ros' / 'lib' / 'apf_planner_ros' / 'planner_node',
                          *sim, '-p', f'method:={method}'], 'planner')]
    procs.wait_for(lambda: all(f'recording {t} ' in procs.log(rec) for t in OUTPUTS), 60,
                   'the recorder to subscribe to the outputs of detector and planner')
    wait_for_graph(procs, int(ros_env['ROS_DOMAIN_ID']))
    player = procs.start([*BAG, 'play', source, '--topics', *INPUTS, '--clock', '100',
                          '--wait-for-subscribers', '30', '--delay', '0.5'], 'player')
    try:
        assert player.wait(120) == 0, procs.dump()
    finally:
        assert procs.terminate(rec) == 0, procs.dump()
        for n in nodes:
            procs.terminate(n)
    return read(out, OUTPUTS)


@pytest.mark.skipif(not BUILT, reason='detector_node is not built')
def test_replay_reproduces_detections_and_commands(procs, ros_env, tmp_path: Path) -> None:
    method = json.loads((SAMPLE / 'sample.json').read_text())['method']
    got = replay(procs, ros_env, SAMPLE, tmp_path / 'replayed', method)
    compare(read(SAMPLE, OUTPUTS), got, 'recorded', REGENERATE)


@pytest.mark.skipif(not BUILT, reason='detector_node is not built')
@pytest.mark.parametrize('variant', ['metadata-v4', 'split-3'])
def test_old_format_copy_replays_like_the_original(procs, ros_env, tmp_path: Path,
                                                   variant: str) -> None:
    # The robot's offline path on a bag of an older rosbag2: the same detector and planner fed
    # from the re-written copy give what they give from the original (whatever the planner's
    # version, so this holds even when the sample itself is due to be regenerated).
    method = json.loads((SAMPLE / 'sample.json').read_text())['method']
    base = replay(procs, ros_env, SAMPLE, tmp_path / 'from_original', method)
    copy = old_format_copy(tmp_path / variant, variant)
    got = replay(procs, ros_env, copy, tmp_path / 'from_copy', method)
    compare(base, got, 'replayed from the original', f'the {variant} copy replays differently')


def compare(want: dict[str, list[tuple[int, Any]]], got: dict[str, list[tuple[int, Any]]],
            reference: str, hint: str) -> None:
    """Assert ``got`` (replayed outputs) matches ``want`` within the tolerances above."""
    report = []

    # -- detections, matched by image stamp ------------------------------------------------
    replayed = {stamp_ns(m): m for _, m in got['/apf/detections']}
    matched = [(m, replayed[stamp_ns(m)]) for _, m in want['/apf/detections']
               if stamp_ns(m) in replayed]
    frac = len(matched) / len(want['/apf/detections'])
    report.append(f'detections: {len(matched)}/{len(want["/apf/detections"])} recorded frames '
                  'detected again')
    assert frac >= 0.9, report
    worst = 0.0
    for a, b in matched:
        assert [o.kind for o in a.objects] == [o.kind for o in b.objects], \
            f'objects at stamp {stamp_ns(a)} differ: recorded {a}, replayed {b}; ' + hint
        for oa, ob in zip(a.objects, b.objects, strict=True):
            d = max(abs(oa.position.x - ob.position.x), abs(oa.position.y - ob.position.y),
                    abs(oa.radius - ob.radius))
            worst = max(worst, d)
            assert d <= 1e-3 and abs(oa.confidence - ob.confidence) <= 0.01, \
                f'detection at stamp {stamp_ns(a)} differs: recorded {oa}, replayed {ob}; ' \
                + hint
    report.append(f'detections: worst position/radius difference {worst * 1e3:.3f} mm')

    # -- planner state sequence and the instants of its changes -------------------------------
    want_states, got_states = transitions(want['/apf/status']), transitions(got['/apf/status'])
    report.append(f'status: {reference} {[s for s, _ in want_states]}, replayed '
                  f'{[s for s, _ in got_states]}')
    t0 = want['/apf/status'][0][0]
    report.append('status: transitions at (bag time from start) recorded ' + ', '.join(
        f'{s} {(t - t0) / 1e9:.3f} s' for s, t in want_states) + '; replayed ' + ', '.join(
        f'{s} {(t - t0) / 1e9:.3f} s' for s, t in got_states) + f'; last replayed: '
        f'{got["/apf/status"][-1][1].detail!r} at {(got["/apf/status"][-1][0] - t0) / 1e9:.3f} s'
        f', distance {got["/apf/status"][-1][1].distance_to_goal:.3f} m')
    if [s for s, _ in got_states] != [s for s, _ in want_states]:
        pytest.fail('planner state sequence differs: ' + '; '.join(report) + '; ' + hint)
    shift = {s: (dict(got_states)[s] - t) / 1e9 for s, t in want_states}

    # -- /cmd_vel against the recorded commands around the same bag time ----------------------
    # From START_SETTLE_S after both runs started moving: the instant the planner first accepts
    # a detection depends on whether the matching odometry arrived before it, which varies by a
    # few frames between runs (checked above with START_TOL_S); after the ramp-up both runs
    # see the same replayed inputs and must agree closely.
    moving = max(dict(want_states)['MOVING'], dict(got_states)['MOVING'])
    t_from = moving + round(START_SETTLE_S * 1e9)
    rec_t = np.array([t for t, _ in want['/cmd_vel']])
    rec_v = np.array([(m.linear.x, m.linear.y, m.angular.z) for _, m in want['/cmd_vel']])
    errs = []
    for t, m in got['/cmd_vel']:
        window = (rec_t >= t - TUBE_NS) & (rec_t <= t + TUBE_NS)
        if t < t_from or not window.any():
            continue
        d = np.abs(rec_v[window] - (m.linear.x, m.linear.y, m.angular.z))
        best = np.argmin(np.maximum(d[:, 0], d[:, 1]) / LIN_TOL + d[:, 2] / ANG_TOL)
        errs.append((max(d[best, 0], d[best, 1]), d[best, 2]))
    lin, ang = np.array([e[0] for e in errs]), np.array([e[1] for e in errs])
    ok = np.mean((lin <= LIN_TOL) & (ang <= ANG_TOL))
    n_want = int(np.sum(rec_t >= t_from))
    report.append(f'cmd_vel: {len(errs)} replayed vs {n_want} recorded; linear error median '
                  f'{np.median(lin):.4f} p95 {np.percentile(lin, 95):.4f} max {lin.max():.4f} m/s, '
                  f'angular median {np.median(ang):.4f} p95 {np.percentile(ang, 95):.4f} max '
                  f'{ang.max():.4f} rad/s; {ok:.1%} within {LIN_TOL} m/s & {ANG_TOL} rad/s')
    print('\n'.join(report))
    report.append(hint)
    final = want_states[-1][0]  # REACHED in a good run
    assert abs(shift['MOVING']) <= START_TOL_S and abs(shift[final]) <= REACHED_TOL_S, report
    assert len(errs) >= 0.8 * n_want, report
    assert ok >= 0.95 and lin.max() <= 0.1, report
