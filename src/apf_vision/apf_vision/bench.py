"""Benchmark of the vision stack: ``python -m apf_vision.bench [--quick] [--no-nodes]``.

Prints (1) detector core ms/frame at 640×480 and 1280×720 on one OpenCV thread, (2) renderer
ms/frame, the detector on frames full of specks, a fuzz campaign of hostile images and camera
models (counts; exceptions must be 0), (3) detector accuracy on seeded random rendered scenes,
(4) node throughput:
fake_camera_node → detector_node as separate processes over DDS, images and detections received
per second by this process at requested camera rates.
"""
from __future__ import annotations

import math
import os
import random
import shutil
import sys
import time
from pathlib import Path

import cv2
import numpy as np
from apf_common.geometry import Pose2D
from apf_common.processes import ProcessGroup
from apf_common.world import World

from apf_common import cli
from apf_vision.camera_model import CameraModel
from apf_vision.detector import Detector, DetectorParams
from apf_vision.render import Renderer, RenderOptions
from apf_vision.scenes import default_camera, polar, scene

PROG = 'python -m apf_vision.bench'
MAX_FUZZ_CASES = 1_000_000  # --fuzz bound [cases] (about 1 ms each: some 20 min)

HARD = RenderOptions(noise_sigma=5.0, blur_ksize=3, brightness=0.8, seed=1)


def _scenes(model: CameraModel) -> dict[str, World]:
    m = default_camera()
    return {
        'empty floor': scene(),
        '1 target + 1 obstacle': scene([*polar(2.0, -0.15, m), 0.05, 0.2],
                                       [[*polar(1.0, 0.2, m), 0.07, 0.2]]),
        '1 target + 4 obstacles': scene(
            [*polar(2.3, 0.05, m), 0.05, 0.2],
            [[*polar(0.8, 0.3, m), 0.08, 0.2], [*polar(1.2, -0.25, m), 0.06, 0.2],
             [*polar(1.6, 0.1, m), 0.07, 0.2], [*polar(1.9, -0.05, m), 0.06, 0.2]]),
    }


def carpet(n_cols: int, n_rows: int, size: int = 7) -> np.ndarray:
    """A 640×480 grey frame with a grid of ``n_cols × n_rows`` small green squares (a hedge)."""
    img = np.full((480, 640, 3), 150, np.uint8)
    for i in range(n_cols):
        for j in range(n_rows):
            x, y = 4 + i * (632 // n_cols), 4 + j * (472 // n_rows)
            img[y:y + size, x:x + size] = (40, 200, 40)
    return img


def bench_clutter(repeat: int) -> list[tuple[int, int, float, int, int]]:
    """Detector cost on frames full of specks, per ``max_objects``.

    Rows: (blobs in the frame, max_objects, ms per frame, detections, clipped).
    """
    model = default_camera()
    rows = []
    for n_cols, n_rows in ((10, 10), (40, 25)):
        img = carpet(n_cols, n_rows)
        for max_objects in (8, 32, 64):
            det = Detector(model, DetectorParams(max_objects=max_objects))
            frame = det.detect(img)
            rows.append((n_cols * n_rows, max_objects,
                         _time_ms(lambda d=det, i=img: d.detect(i), repeat),
                         len(frame.detections), frame.clipped))
    return rows


def bench_fuzz(n: int, seed: int = 0) -> dict[str, int]:
    """Random hostile images and camera models through the codec, the camera model and detector.

    Each case draws an image layout (encoding, size, step, buffer length; random or structured
    pixels) and CameraInfo-like intrinsics (finite, NaN, inf, huge, negative values), then runs
    what detector_node runs. Counts each outcome; ``exceptions`` (anything but the cores' own
    refusals) and ``invalid_detections`` must be 0.
    """
    from apf_vision.camera_model import CameraModelError, Intrinsics, Mounting  # noqa: PLC0415
    from apf_vision.image_codec import ImageFormatError, decode  # noqa: PLC0415

    rng = np.random.default_rng(seed)
    wild = [0.0, -1.0, math.nan, math.inf, -math.inf, 1e308, 1e-308]
    counts = dict.fromkeys(('cases', 'image_refused', 'camera_refused', 'size_mismatch',
                            'frames_detected', 'detections', 'invalid_detections',
                            'exceptions'), 0)
    for _ in range(n):
        counts['cases'] += 1
        hostile = rng.random() < 0.5  # else a well-formed image of a random size
        w = int(rng.choice([1, 3, 15, 16, 17, 64, 160, 320, 640, 100_000] if hostile
                           else [16, 17, 64, 160, 320, 640]))
        h = int(rng.choice([1, 3, 16, 48, 120, 240, 480, 70_000] if hostile
                           else [16, 48, 120, 240, 480]))
        enc = str(rng.choice(['bgr8', 'rgb8', 'mono8', 'bgra8', ''] if hostile
                             else ['bgr8', 'rgb8']))
        step = w * 3 + int(rng.choice([0, 1, 4, -1, 10**6] if hostile else [0, 0, 4]))
        size = step * h + int(rng.choice([0, -1, 1, -step] if hostile else [0]))
        size = max(0, min(size, 2_000_000))
        data = rng.integers(0, 256, size, dtype=np.uint8).tobytes()
        fx = float(rng.choice([w * 0.87, w * 0.87, float(rng.choice(wild)), w * 1e4]))
        k = [fx, 0.0, (w - 1) / 2, 0.0, fx, (h - 1) / 2, 0.0, 0.0, 1.0]
        if rng.random() < 0.2:
            k[int(rng.integers(0, 9))] = float(rng.choice(wild))
        d = [0.0] * 5
        if rng.random() < 0.2:
            d[int(rng.integers(0, 5))] = float(rng.choice([*wild, 0.1, -0.3]))
        try:
            try:
                img = decode(enc, w, h, step, data)
            except ImageFormatError:
                counts['image_refused'] += 1
                continue
            if rng.random() < 0.5:  # structured content: coloured blocks to fit
                img = img.copy()  # the decoded image is a read-only view of the buffer
                for _ in range(int(rng.integers(1, 20))):
                    x, y = int(rng.integers(0, w)), int(rng.integers(0, h))
                    img[y:y + int(rng.integers(1, 60)), x:x + int(rng.integers(1, 60))] = \
                        (0, 0, 220) if rng.random() < 0.5 else (40, 200, 40)
            try:
                cam_w = w if rng.random() < 0.9 else w + 1
                model = CameraModel(Intrinsics(cam_w, h, tuple(k), tuple(d)), Mounting())
            except CameraModelError:
                counts['camera_refused'] += 1
                continue
            try:
                frame = Detector(model).detect(img)
            except ValueError:
                counts['size_mismatch'] += 1
                continue
            counts['frames_detected'] += 1
            counts['detections'] += len(frame.detections)
            counts['invalid_detections'] += sum(not x.is_valid() for x in frame.detections)
        except Exception:
            counts['exceptions'] += 1
    return counts


def _time_ms(fn: object, repeat: int) -> float:
    """Median CPU time of this thread per ``fn()`` [ms].

    CPU time, not wall time: on a shared machine wall time mostly measures the other processes.
    """
    assert callable(fn)
    fn()
    samples = []
    for _ in range(repeat):
        t0 = time.thread_time()
        fn()
        samples.append(time.thread_time() - t0)
    return 1e3 * float(np.median(samples))


def bench_cores(repeat: int) -> list[tuple[str, str, str, float, float]]:
    """Rows (resolution, scene, options, detector ms, renderer ms)."""
    rows = []
    for w, h in ((640, 480), (1280, 720)):
        hfov = math.radians(60.0)
        model = default_camera(w, h, hfov)
        det = Detector(model)
        for name, world in _scenes(model).items():
            for opt_name, opt in (('clean', RenderOptions()), ('noise5+blur3+0.8', HARD)):
                r = Renderer(model, world, opt)
                img = r.render(Pose2D(0.0, 0.0, 0.0))
                rows.append((f'{w}x{h}', name, opt_name, _time_ms(lambda d=det, i=img: d.detect(i),
                                                                  repeat),
                             _time_ms(lambda r=r: r.render(Pose2D(0.0, 0.0, 0.0)), repeat)))
    return rows


CONDITIONS = {
    'clean': RenderOptions(),
    'brightness x0.7': RenderOptions(brightness=0.7),
    'brightness x1.3': RenderOptions(brightness=1.3),
    'noise sigma 5': RenderOptions(noise_sigma=5.0, seed=3),
    'blur 3x3': RenderOptions(blur_ksize=3),
    'x0.7 + noise 5 + blur 3': RenderOptions(brightness=0.7, noise_sigma=5.0, blur_ksize=3, seed=4),
    'x1.3 + noise 5 + blur 3': RenderOptions(brightness=1.3, noise_sigma=5.0, blur_ksize=3, seed=5),
}


def bench_accuracy(n: int) -> list[tuple[str, int, float, float, float, float, int]]:
    """Detector accuracy on ``n`` seeded random scenes per image condition.

    Each scene has one fully visible target and one obstacle 0.4–2.5 m from the camera. Rows:
    (condition, objects, median and max position error as a fraction of the tolerance
    max(3 cm, 3 % of range), median and max relative radius error, misses).
    """
    model = default_camera()
    det = Detector(model)
    rng = np.random.default_rng(0)
    scenes: list[list[list[float]]] = []
    while len(scenes) < n:
        objs = []
        for side in (-1.0, 1.0):
            r = rng.uniform(0.03, 0.12)
            d = rng.uniform(0.4, 2.5)
            objs.append([*polar(d, side * rng.uniform(0.02, math.radians(26)), model), r,
                         rng.uniform(0.1, 0.22), d])
        if all(_fully_visible(model, o) for o in objs) and _apart(model, objs):
            scenes.append(objs)
    rows = []
    for name, opt in CONDITIONS.items():
        pos, rad, misses = [], [], 0
        for objs in scenes:
            world = scene(objs[0][:4], [objs[1][:4]])
            dets = det.detect(Renderer(model, world, opt).render(Pose2D(0, 0, 0))).detections
            for colour, o in enumerate(objs):
                same = [x for x in dets if x.colour == colour]
                if not same:
                    misses += 1
                    continue
                errs = [math.hypot(x.x_m - o[0], x.y_m - o[1]) for x in same]
                best = same[int(np.argmin(errs))]
                err = min(errs)
                pos.append(err / max(0.03, 0.03 * o[4]))
                rad.append(abs(best.radius_m - o[2]) / o[2])
        rows.append((name, 2 * n, float(np.median(pos)), float(np.max(pos)),
                     float(np.median(rad)), float(np.max(rad)), misses))
    return rows


def _bbox(model: CameraModel, o: list[float]) -> tuple[float, float, float, float]:
    a = np.linspace(0, 2 * math.pi, 48, endpoint=False)
    ring = np.column_stack((o[0] + o[2] * np.cos(a), o[1] + o[2] * np.sin(a)))
    pts = np.vstack((np.column_stack((ring, np.zeros(48))),
                     np.column_stack((ring, np.full(48, o[3])))))
    uv, _ = model.project_base(pts)
    return uv[:, 0].min(), uv[:, 1].min(), uv[:, 0].max(), uv[:, 1].max()


def _fully_visible(model: CameraModel, o: list[float]) -> bool:
    u0, v0, u1, v1 = _bbox(model, o)
    return u0 > 3 and v0 > 3 and u1 < model.intrinsics.width - 4 and \
        v1 < model.intrinsics.height - 4


def _apart(model: CameraModel, objs: list[list[float]]) -> bool:
    a, b = _bbox(model, objs[0]), _bbox(model, objs[1])
    return a[0] > b[2] + 4 or b[0] > a[2] + 4


def _exe(name: str) -> list[str]:
    found = shutil.which(name)
    if found:
        return [found]
    here = Path(sys.prefix)
    for prefix in [*os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep), str(here)]:
        p = Path(prefix) / 'lib' / 'apf_vision' / name
        if p.exists():
            return [str(p)]
    return [sys.executable, '-m', f'apf_vision.{name}']


def bench_nodes(rates: list[float], seconds: float) -> list[tuple[float, float, float, float,
                                                                    float, float]]:
    """Throughput of fake_camera_node → detector_node as separate processes over real DDS.

    This process subscribes only to the (small) detections and /diagnostics, so it does not
    compete for the images. Rows: (requested fps, camera frames/s and detector frames/s from the
    nodes' diagnostics, detections/s received here, detector ms/frame and fake camera render
    ms/frame from the diagnostics).
    """
    import rclpy  # noqa: PLC0415  (only the node part of the benchmark needs ROS)
    from diagnostic_msgs.msg import DiagnosticArray  # noqa: PLC0415
    from rclpy.context import Context  # noqa: PLC0415
    from rclpy.executors import SingleThreadedExecutor  # noqa: PLC0415

    from apf_msgs.msg import Detections  # noqa: PLC0415

    domain = int(os.environ.get('APF_BENCH_DOMAIN_ID', random.randint(150, 199)))
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    rows = []
    for fps in rates:
        group = ProcessGroup(env)  # no log dir: the nodes' output is discarded
        group.start([*_exe('fake_camera_node'), '--ros-args', '-p', f'fps:={fps}'],
                    'fake_camera_node')
        group.start(_exe('detector_node'), 'detector_node')
        ctx = Context()
        rclpy.init(context=ctx, domain_id=domain)
        node = rclpy.create_node('vision_bench', context=ctx)
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        counts = {'det': 0}
        diag: dict[str, dict[str, list[float]]] = {'fake_camera_node': {}, 'detector_node': {}}

        def on_det(_msg: object, counts: dict[str, int] = counts) -> None:
            counts['det'] += 1

        def on_diag(msg: DiagnosticArray,
                    diag: dict[str, dict[str, list[float]]] = diag) -> None:
            for st in msg.status:
                if st.hardware_id in diag:
                    for kv in st.values:
                        try:  # some values are text ('640x480 fx=554.3'): not measured
                            diag[st.hardware_id].setdefault(kv.key, []).append(float(kv.value))
                        except ValueError:
                            pass

        node.create_subscription(Detections, 'apf/detections', on_det, 10)
        node.create_subscription(DiagnosticArray, '/diagnostics', on_diag, 10)
        try:
            deadline = time.monotonic() + 20.0
            while counts['det'] < 5 and time.monotonic() < deadline:
                ex.spin_once(timeout_sec=0.05)
            counts['det'] = 0
            for d in diag.values():
                d.clear()
            t0 = time.monotonic()
            while time.monotonic() - t0 < seconds:
                ex.spin_once(timeout_sec=0.05)
            dt = time.monotonic() - t0

            def med(node_name: str, key: str,
                    diag: dict[str, dict[str, list[float]]] = diag) -> float:
                vals = diag[node_name].get(key, [])
                return float(np.median(vals)) if vals else float('nan')

            rows.append((fps, med('fake_camera_node', 'rate_hz'), med('detector_node', 'rate_hz'),
                         counts['det'] / dt, med('detector_node', 'ms_per_frame'),
                         med('fake_camera_node', 'render_ms_mean')))
        finally:
            ex.remove_node(node)
            node.destroy_node()
            ex.shutdown()
            rclpy.shutdown(context=ctx)
            group.stop_all()  # SIGTERM, SIGKILL after the harness's bound
    return rows


@cli.guard_main(PROG, cv2.error)
def main(argv: list[str] | None = None) -> int:
    """Run the benchmark and print the tables."""
    ap = cli.Parser(prog=PROG, description=__doc__)
    ap.add_argument('--quick', action='store_true', help='fewer repetitions')
    ap.add_argument('--no-nodes', action='store_true', help='skip the DDS throughput part')
    ap.add_argument('--fuzz', type=cli.int_in(0, MAX_FUZZ_CASES), default=0, metavar='N',
                    help='only run N random hostile cases through the cores and print the counts')
    args = ap.parse_args(argv)
    if args.fuzz:
        counts = bench_fuzz(args.fuzz)
        print('| outcome | count |\n|---|---|')
        for key, value in counts.items():
            print(f'| {key} | {value} |')
        return 0
    cv2.setNumThreads(1)
    repeat = 30 if args.quick else 200
    print(f'# apf_vision benchmark (OpenCV {cv2.__version__}, 1 OpenCV thread, median thread CPU '
          f'time of '
          f'{repeat}; {os.cpu_count()} CPUs, load {os.getloadavg()[0]:.1f})')
    print('\n| resolution | scene | image | detector [ms/frame] | renderer [ms/frame] |')
    print('|---|---|---|---|---|')
    for res, name, opt, det_ms, ren_ms in bench_cores(repeat):
        print(f'| {res} | {name} | {opt} | {det_ms:.2f} | {ren_ms:.2f} |')
    print('\n| blobs in the frame | max_objects | detector [ms/frame] | detections | clipped |')
    print('|---|---|---|---|---|')
    for n, cap, ms, n_det, clipped in bench_clutter(max(5, repeat // 10)):
        print(f'| {n} | {cap} | {ms:.2f} | {n_det} | {clipped} |')
    print('\n| fuzz outcome (random hostile images and camera models) | count |\n|---|---|')
    for key, value in bench_fuzz(2000 if args.quick else 10000).items():
        print(f'| {key} | {value} |')
    print('\n| condition | objects | position error / tolerance, median | max | '
          'radius error, median | max | missed |')
    print('|---|---|---|---|---|---|---|')
    for name, n, pm, px, rm, rx, miss in bench_accuracy(20 if args.quick else 100):
        print(f'| {name} | {n} | {pm:.2f} | {px:.2f} | {100 * rm:.1f} % | {100 * rx:.1f} % | '
              f'{miss} |')
    if args.no_nodes:
        return 0
    print('\n| camera fps requested | camera frames/s | detector frames/s | detections/s '
          'received | detector node ms/frame | render ms/frame |')
    print('|---|---|---|---|---|---|')
    for fps, cam_hz, det_hz, got_hz, det_ms, ren_ms in bench_nodes(
            [15.0, 30.0, 60.0], 4.0 if args.quick else 8.0):
        print(f'| {fps:.0f} | {cam_hz:.1f} | {det_hz:.1f} | {got_hz:.1f} | {det_ms:.2f} | '
              f'{ren_ms:.2f} |')
    return 0


if __name__ == '__main__':
    sys.exit(main())
