"""The vision nodes' parameter tables (:class:`apf_common.params.ParamTable`), one per node.

Each field carries its description, unit and range; :meth:`cross_errors` builds the core objects
(camera model, detector settings, world file, calibration) and reports what they refuse, so a
start-up value, a params file and a ``set_parameters`` call are checked the same way, before
anything is applied. :class:`apf_common.node.ParamBinding` declares the tables. Pure: no rclpy.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

from apf_common.params import ParamTable
from apf_common.params import param as _p
from apf_common.world import World, find_world, load_world

from apf_vision.camera_model import (
    CameraModelError,
    Intrinsics,
    Mounting,
    load_camera_info_url,
    pinhole_from_fov,
)
from apf_vision.detector import DetectorParams
from apf_vision.render import RenderOptions
from apf_vision.segmentation import HsvRange, SegmentationParams


@dataclass(frozen=True)
class MountingParams(ParamTable):
    """Where the camera sits on the robot: shared by detector_node and fake_camera_node."""

    camera_x_m: float = _p(0.16, 'Camera optical centre forward of base_link [m].', -2.0, 2.0)
    camera_y_m: float = _p(0.0, 'Camera optical centre left of base_link [m].', -2.0, 2.0)
    camera_height_m: float = _p(0.25, 'Camera optical centre above the floor [m].', 0.02, 3.0)
    camera_pitch_rad: float = _p(0.35, 'Camera tilt, positive looks down [rad].', -1.5, 1.5)
    camera_yaw_rad: float = _p(0.0, 'Camera pan, positive looks left [rad].', -3.1416, 3.1416)

    def mounting(self) -> Mounting:
        """The core Mounting (raises CameraModelError when it cannot be)."""
        return Mounting(self.camera_x_m, self.camera_y_m, self.camera_height_m,
                        self.camera_pitch_rad, self.camera_yaw_rad)

    def cross_errors(self) -> list[str]:
        """The mounting's own checks."""
        try:
            self.mounting()
        except CameraModelError as err:
            return [str(err)]
        return []


def _calibration_errors(url: str) -> list[str]:
    if not url:
        return []
    try:
        load_camera_info_url(url)
    except CameraModelError as err:
        return [f'camera_info_url: {err}']
    return []


@dataclass(frozen=True)
class DetectorNodeParams(MountingParams):
    """detector_node: colour thresholds, blob clean-up, geometry limits, mounting, outputs."""

    TABLE_NAME: ClassVar[str] = 'detector_node'

    red_hue_low_max: int = _p(10, 'Red, lower hue range 0..this (OpenCV hue 0..179).', 0, 179)
    red_hue_high_min: int = _p(168, 'Red, upper hue range this..179 (red wraps around 0).', 0,
                               179)
    red_sat_min: int = _p(110, 'Red, minimum saturation.', 0, 255)
    red_val_min: int = _p(50, 'Red, minimum value (brightness).', 0, 255)
    green_hue_min: int = _p(40, 'Green, minimum hue.', 0, 179)
    green_hue_max: int = _p(85, 'Green, maximum hue.', 0, 179)
    green_sat_min: int = _p(90, 'Green, minimum saturation.', 0, 255)
    green_val_min: int = _p(40, 'Green, minimum value (brightness).', 0, 255)
    open_ksize: int = _p(3, 'Morphological opening kernel [px] (removes specks), 0 = off.', 0, 15)
    close_ksize: int = _p(3, 'Morphological closing kernel [px] (fills holes), 0 = off.', 0, 15)
    min_area_px: int = _p(40, 'Smallest blob kept [px^2].', 1, 1_000_000)
    downscale: int = _p(4, 'Coarse pass on an image this many times smaller (1 = off).', 1, 4)
    max_objects: int = _p(32, 'Most blobs examined per frame: the largest are kept (the largest '
                          'red one always); a frame with more is reported as clipped on '
                          '/diagnostics. Bounds the cost of a frame full of specks.', 1, 256)
    min_radius_m: float = _p(0.01, 'Smallest plausible object radius [m].', 0.001, 2.0)
    max_radius_m: float = _p(0.5, 'Largest plausible object radius [m].', 0.001, 5.0)
    default_radius_m: float = _p(0.06, 'Radius assumed when it cannot be measured [m].', 0.001,
                                 5.0)
    max_range_m: float = _p(6.0, 'Detections farther from base_link are dropped [m].', 0.1,
                            100.0)
    min_confidence: float = _p(0.1, 'Detections below this confidence are dropped.', 0.0, 1.0)
    camera_info_url: str = _p('', 'Calibration YAML used until camera/camera_info arrives '
                              '(file://, package:// or a path); empty = wait for the topic.')
    publish_debug_image: bool = _p(True, 'Publish apf/debug_image (only while subscribed).')
    debug_image_max_rate_hz: float = _p(5.0, 'At most this many debug images per second '
                                        '[Hz].', 0.1, 120.0)
    base_frame_id: str = _p('base_link', 'frame_id of the detections.', read_only=True)
    num_threads: int = _p(1, 'OpenCV threads (1 leaves the other cores to the stack).', 1, 16)

    def detector_params(self) -> DetectorParams:
        """The detector core's settings (raises ValueError when inconsistent)."""
        seg = SegmentationParams(
            red=(HsvRange(0, self.red_hue_low_max, self.red_sat_min, 255, self.red_val_min, 255),
                 HsvRange(self.red_hue_high_min, 179, self.red_sat_min, 255, self.red_val_min,
                          255)),
            green=(HsvRange(self.green_hue_min, self.green_hue_max, self.green_sat_min, 255,
                            self.green_val_min, 255),),
            open_ksize=self.open_ksize, close_ksize=self.close_ksize,
            min_area_px=self.min_area_px, downscale=self.downscale)
        return DetectorParams(seg, self.min_radius_m, self.max_radius_m, self.default_radius_m,
                              self.max_range_m, self.min_confidence, self.max_objects)

    def cross_errors(self) -> list[str]:
        """Consistent thresholds and radii, a usable mounting and calibration file."""
        errs = super().cross_errors()
        try:
            self.detector_params()
        except ValueError as err:
            errs.append(str(err))
        return errs + _calibration_errors(self.camera_info_url)


@dataclass(frozen=True)
class FakeCameraParams(MountingParams):
    """fake_camera_node: the world, the simulated camera and its image degradations."""

    TABLE_NAME: ClassVar[str] = 'fake_camera_node'

    world_file: str = _p('', "World YAML (docs/CONTRACTS.md); empty = apf_common's "
                         'share/apf_common/worlds/default.yaml.')
    fps: float = _p(15.0, 'Frame rate [1/s].', 0.5, 120.0)
    width: int = _p(640, 'Image width [px] (ignored when camera_info_url is set).', 16, 4096)
    height: int = _p(480, 'Image height [px] (ignored when camera_info_url is set).', 16, 4096)
    hfov_deg: float = _p(60.0, 'Horizontal field of view of the ideal pinhole [deg].', 10.0,
                         170.0)
    camera_info_url: str = _p('', 'camera_calibration YAML to use instead of width/height/hfov '
                              '(file://, package:// or a path).')
    noise_sigma: float = _p(0.0, 'Gaussian image noise standard deviation [grey levels].', 0.0,
                            50.0)
    brightness: float = _p(1.0, 'Brightness multiplier on the world lighting.', 0.1, 3.0)
    blur_ksize: int = _p(0, 'Gaussian blur kernel [px], odd; 0 = off.', 0, 31)
    seed: int = _p(0, 'Seed of the image noise.', 0, 2**31 - 1)
    world_start_s: float = _p(0.0, 'ROS time [s] at which world time is 0 (moving objects of '
                              'the world file start then); 0 = the stamp of the first /odom '
                              'received. Give the mission monitor the same value.', 0.0, 1e11)
    odom_extrapolation_max_s: float = _p(0.08, 'A frame is rendered from the odometry pose at '
                                         'its stamp, extrapolated at most this far beyond the '
                                         'newest /odom (two 25 Hz odometry periods and the age '
                                         'of its STATUS); when /odom is later than that (a '
                                         'loaded computer), the frame is taken at newest + '
                                         'this, and stamped so [s].', 0.0, 5.0)
    render_ahead_max_s: float = _p(0.01, 'A frame is rendered ahead for an instant that '
                                   'far ahead at most: its stamp is the instant it shows, '
                                   'about one render time after the tick, and it is published '
                                   'no earlier than its stamp (an ideal camera: exposure at the '
                                   'stamp, delivered then); 0 = render the tick instant and '
                                   'publish when done (the render time counts as latency) [s].',
                                   0.0, 0.1)
    odom_stale_s: float = _p(0.5, 'No /odom for this long: the base is taken as standing at '
                             'its last pose (its watchdog has stopped it) and frames are taken '
                             'at their capture time again [s].', 0.0, 60.0)
    frame_id: str = _p('camera_optical', 'frame_id of the images.', read_only=True)
    num_threads: int = _p(1, 'OpenCV threads (1 leaves the other cores to the stack).', 1, 16)

    def world(self) -> World:
        """The world file (raises WorldError naming the file and the key)."""
        return load_world(self.world_file or find_world('default'))

    def intrinsics(self) -> Intrinsics:
        """The calibration file's intrinsics, or the ideal pinhole of width/height/hfov_deg."""
        if self.camera_info_url:
            return load_camera_info_url(self.camera_info_url)
        return pinhole_from_fov(self.width, self.height, math.radians(self.hfov_deg))

    def render_options(self) -> RenderOptions:
        """Noise, brightness, blur and seed for the renderer."""
        return RenderOptions(self.noise_sigma, self.brightness, self.blur_ksize, self.seed)

    def cross_errors(self) -> list[str]:
        """A readable world file, a usable camera and render options."""
        errs = super().cross_errors()
        for build in (self.world, self.intrinsics, self.render_options):
            try:
                build()
            except ValueError as err:  # WorldError, CameraModelError, RenderOptions' checks
                errs.append(str(err))
        if self.odom_stale_s < self.odom_extrapolation_max_s:
            errs.append(f'odom_stale_s ({self.odom_stale_s}) must be >= '
                        f'odom_extrapolation_max_s ({self.odom_extrapolation_max_s})')
        return errs


@dataclass(frozen=True)
class CameraNodeParams(ParamTable):
    """camera_node: the device and the mode requested, the calibration, reopening."""

    TABLE_NAME: ClassVar[str] = 'camera_node'

    device: str = _p('0', 'Camera index ("0"), device path (/dev/video2) or video file.',
                     read_only=True)
    width: int = _p(640, 'Requested frame width [px].', 16, 4096, read_only=True)
    height: int = _p(480, 'Requested frame height [px].', 16, 4096, read_only=True)
    fps: float = _p(30.0, 'Requested and published frame rate [1/s].', 0.5, 240.0,
                    read_only=True)
    frame_id: str = _p('camera_optical', 'frame_id of the images.', read_only=True)
    camera_info_url: str = _p('', 'camera_calibration YAML (file://, package:// or a path); '
                              'empty = an uncalibrated pinhole with default_hfov_deg. Loaded '
                              'by configure (a bad file fails it).')
    default_hfov_deg: float = _p(60.0, 'Horizontal FOV assumed without calibration [deg].',
                                 10.0, 170.0)
    reopen_period_s: float = _p(1.0, 'Wait between attempts to reopen a failed camera [s].',
                                0.05, 60.0)
    autostart: bool = _p(True, 'Configure and activate at start-up (false: wait for a '
                         'lifecycle manager).', read_only=True)
