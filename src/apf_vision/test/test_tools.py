from __future__ import annotations

import math
from pathlib import Path

import cv2
import numpy as np
import pytest
import yaml
from apf_common.params import ParamTable
from apf_common.world import Pose2D
from apf_vision.detector import Detector, DetectorParams
from apf_vision.image_codec import ImageFormatError, decode, encode_bgr
from apf_vision.node_params import CameraNodeParams, DetectorNodeParams, FakeCameraParams
from apf_vision.render import Renderer, RenderOptions
from apf_vision.scenes import default_camera, polar, scene

from apf_vision import pixel_to_floor, tune

MODEL = default_camera()


def sample(brightness: float = 0.75) -> tuple[np.ndarray, list[float], list[float]]:
    t = [*polar(1.3, -0.2, MODEL), 0.05, 0.2]
    o = [*polar(0.9, 0.2, MODEL), 0.07, 0.2]
    opts = RenderOptions(brightness=brightness, noise_sigma=4.0, seed=2)
    return Renderer(MODEL, scene(t, [o]), opts).render(Pose2D(0, 0, 0)), t, o


def test_tune_writes_params_the_detector_works_with(tmp_path: Path) -> None:
    img, t, o = sample()
    path = tmp_path / 'sample.png'
    cv2.imwrite(str(path), img)
    out = tmp_path / 'params.yaml'
    assert tune.main([str(path), '--out', str(out), '--preview', str(tmp_path / 'p.png')]) == 0
    values = yaml.safe_load(out.read_text())['/**/detector_node']['ros__parameters']
    params = DetectorNodeParams.from_mapping(values).detector_params()  # valid for the node
    dets = Detector(MODEL, params).detect(img).detections
    assert sorted(d.colour for d in dets) == [0, 1]
    for d in dets:
        want = t if d.colour == 0 else o
        assert math.hypot(d.x_m - want[0], d.y_m - want[1]) < 0.04
    assert (tmp_path / 'p.png').exists()


def test_tune_roi_and_errors(tmp_path: Path) -> None:
    img, _, _ = sample()
    grey = np.full_like(img, 128)
    with pytest.raises(tune.TuneError, match='red pixels'):
        tune.tune(grey)
    red_only = tune.tune(img, red_roi=(250, 100, 200, 300))
    assert red_only.red_hue_low_max >= 2
    path = tmp_path / 'grey.png'
    cv2.imwrite(str(path), grey)
    assert tune.main([str(path), '--out', str(tmp_path / 'x.yaml')]) == 1
    assert tune.main([str(tmp_path / 'missing.png')]) == 2


def test_tuned_thresholds_reject_the_floor() -> None:
    img, _, _ = sample(1.3)
    tuned = tune.tune(img)
    empty = Renderer(MODEL, scene()).render(Pose2D(0, 0, 0))
    assert Detector(MODEL, DetectorParams(tuned.segmentation())).detect(empty).detections == ()


def test_pixel_to_floor_prints_floor_points(capsys: pytest.CaptureFixture[str]) -> None:
    assert pixel_to_floor.main(['319.5,239.5', '320,10']) == 0
    out = capsys.readouterr().out.splitlines()
    x_expected = 0.16 + 0.25 / math.tan(0.35)
    assert f'x={x_expected:.3f} m, y=+0.000 m' in out[0]
    assert 'above the horizon' in out[1]
    assert pixel_to_floor.main(['319.5,239.5', '--camera-height-m', '0.5']) == 0
    assert f'x={0.16 + 0.5 / math.tan(0.35):.3f}' in capsys.readouterr().out


def test_image_codec_round_trip_padding_and_errors() -> None:
    img, _, _ = sample()
    enc, w, h, step, data = encode_bgr(img)
    assert (enc, w, h, step) == ('bgr8', 640, 480, 1920)
    assert np.array_equal(decode(enc, w, h, step, data), img)
    rgb = np.ascontiguousarray(img[..., ::-1])
    assert np.array_equal(decode('rgb8', w, h, step, rgb.tobytes()), img)
    padded = np.zeros((h, 2000), np.uint8)
    padded[:, :1920] = img.reshape(h, -1)
    assert np.array_equal(decode('bgr8', w, h, 2000, padded.tobytes()), img)
    with pytest.raises(ImageFormatError, match="'mono8' not supported"):
        decode('mono8', w, h, w, bytes(w * h))
    with pytest.raises(ImageFormatError, match='malformed'):
        decode('bgr8', w, h, step, data[:-1])
    with pytest.raises(ImageFormatError, match='step'):
        decode('bgr8', w, h, 100, data)


TABLES: dict[str, type[ParamTable]] = {
    'detector': DetectorNodeParams, 'fake_camera': FakeCameraParams, 'camera': CameraNodeParams}


@pytest.mark.parametrize('name', list(TABLES))
def test_shipped_param_files_match_the_declared_defaults(name: str) -> None:
    path = Path(__file__).resolve().parents[1] / 'config' / f'{name}.yaml'
    values = yaml.safe_load(path.read_text())[f'/**/{name}_node']['ros__parameters']
    defaults = {s.name: s.default for s in TABLES[name].specs()}
    assert set(values) <= set(defaults), set(values) - set(defaults)
    for k, v in values.items():
        assert v == defaults[k], k
