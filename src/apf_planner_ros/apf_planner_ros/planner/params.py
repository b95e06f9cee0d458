"""Typed parameters of the planner node, with ranges, descriptions and cross-field validation.

:class:`PlannerParams` is the planner's :class:`apf_common.params.ParamTable`: each field is made
with :func:`~apf_common.params.param` (``_p`` here: default, description with the unit, range,
choices, read-only), the base class checks types, finiteness and ranges, and
:meth:`PlannerParams.cross_errors` holds the rules between fields. The node declares the table
with :class:`apf_common.node.ParamBinding`, so a ``ros2 param set``, a params file and the tests
go through the same checks (:meth:`~apf_common.params.ParamTable.from_mapping`).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from apf_common.params import ParamError, ParamSpec, ParamTable
from apf_common.params import param as _p

from apf_planner_ros.core.api import ApfParams, Method

__all__ = ['DRIVE_MODES', 'ParamError', 'ParamSpec', 'PlannerParams', 'param_specs']

DRIVE_MODES = ('holonomic', 'differential')


@dataclass(frozen=True)
class PlannerParams(ParamTable):
    """Every tunable of the planner (units in the names; metres, seconds, radians)."""

    TABLE_NAME: ClassVar[str] = 'planner'

    # Control loop and force model.
    rate_hz: float = _p(20.0, 'Control rate of the timer [Hz]; with react_to_detections the '
                        'least rate, filling in between slow detections.', 1.0, 200.0)
    react_to_detections: bool = _p(True, 'Tick on every detections message (low latency); the '
                                   'timer ticks only when none came for a period, or for 1.5 '
                                   'periods after one (the next frame is about due).')
    method: str = _p('robust', 'APF force model.', choices=tuple(m.value for m in Method))
    drive_mode: str = _p('holonomic', 'holonomic (mecanum: vx, vy + heading on target) or '
                         'differential (turn to the force, then drive).', choices=DRIVE_MODES)
    xi: float = _p(1.0, 'Attractive gain xi [1/m^2 force units].', 1e-9, 1e9)
    eta: float = _p(0.005, 'Repulsive gain eta.', 0.0, 1e9)
    influence_radius_m: float = _p(0.8, 'Obstacle influence distance rho0 (clearance) [m].',
                                   0.01, 10.0)
    kappa_m: float = _p(2.13, 'Gaussian width kappa of eq. 8 (and R of Sfeir) [m].', 1e-3, 100.0)
    alpha: float = _p(0.5, 'Repulsion X component scale alpha of eq. 9.', -1.0, 1.0)
    beta: float = _p(-0.5, 'Repulsion Y component scale beta of eq. 10 (must differ from alpha).',
                     -1.0, 1.0)
    component_scaling: bool = _p(False, 'Apply alpha, beta to khatib/krogh/sfeir too.')
    apf_frame_yaw_rad: float = _p(0.0, 'Yaw of the frame in which alpha/beta scale the '
                                  'repulsion components, relative to odom (sun and '
                                  'component_scaling only) [rad].', -3.1416, 3.1416)
    robot_radius_m: float = _p(0.245, 'Radius of the circle around the robot body [m]; at least '
                               'half the body diagonal (0.32 x 0.36 m -> 0.241) so the body '
                               'can turn in place inside it.', 0.0, 2.0)

    # Command shaping.
    max_speed_mps: float = _p(0.25, 'Maximum translational speed [m/s].', 0.01, 5.0)
    min_speed_mps: float = _p(0.03, 'Speed floor of the goal slow-down [m/s].', 0.0, 5.0)
    max_accel_mps2: float = _p(0.5, 'Maximum translational acceleration [m/s^2].', 0.01, 20.0)
    max_angular_radps: float = _p(1.5, 'Maximum yaw rate [rad/s].', 0.01, 20.0)
    max_angular_accel_radps2: float = _p(4.0, 'Maximum yaw acceleration [rad/s^2].', 0.01, 100.0)
    heading_gain: float = _p(2.0, 'Proportional gain of the heading controller [1/s].', 0.0, 50.0)
    slow_down_radius_m: float = _p(0.4, 'Distance before arrival where speed ramps down [m].',
                                   0.0, 10.0)
    travel_view_offset_rad: float = _p(0.2, 'Holonomic: largest angle between the camera axis and '
                                       'the direction of travel, used to keep the target in '
                                       'view [rad].', 0.0, 1.0)
    blind_speed_factor: float = _p(0.6, 'Speed scale when moving in a direction outside the '
                                   "camera's field of view (holonomic).", 0.0, 1.0)
    guard_margin_m: float = _p(0.03, 'The braking guard stops the robot this far from an '
                               'obstacle (clearance between circles) [m].', 0.0, 1.0)
    safety_margin_m: float = _p(0.05, 'Safety filter (any method): the robot circle never '
                                'moves closer than this to a tracked obstacle; covers the '
                                'error of tracked positions [m].', 0.0, 1.0)
    safety_reaction_s: float = _p(0.2, 'Safety filter: delay from command to braking it assumes '
                                  '(tick period, transport, wheel ramps) [s].', 0.0, 2.0)
    goal_tolerance_m: float = _p(0.05, 'Arrival tolerance [m] (see stop_at_target_surface).',
                                 0.001, 2.0)
    stop_at_target_surface: bool = _p(True, 'Arrive when the robot circle is within '
                                      'goal_tolerance_m of the target cylinder (else the robot '
                                      "centre within goal_tolerance_m of the target's centre).")

    # Inputs and safety.
    input_timeout_s: float = _p(0.5, 'Detections or odometry older than this stop the robot [s].',
                                0.01, 10.0)
    target_timeout_s: float = _p(2.0, 'Target not seen for this long while it should be in view '
                                 '-> TARGET_LOST [s].', 0.05, 60.0)
    min_confidence: float = _p(0.1, 'Detections below this confidence are ignored (a target '
                               'partly hidden behind an obstacle comes with ~0.2).', 0.0, 1.0)
    pose_history_s: float = _p(2.0, 'Odometry history kept to place late detections [s].',
                               0.1, 30.0)
    max_pose_extrapolation_s: float = _p(0.15, 'Detections stamped up to this much after the '
                                         'newest odometry, and the tick\'s own time, get the '
                                         'pose extrapolated at the motion between the two '
                                         'newest [s].', 0.0, 1.0)

    # World model.
    association_gate_m: float = _p(0.15, "A detection within this distance of a track's "
                                   'predicted position may update it (the gate widens with the '
                                   "prediction's uncertainty, up to 3x) [m].", 0.01, 2.0)
    smoothing: float = _p(0.35, 'Weight of a new detection in the exponential smoothing of a '
                          "track's radius (1 = no smoothing), scaled by its confidence; positions "
                          'and velocities come from the constant-velocity filter (track_*).',
                          0.01, 1.0)
    obstacle_forget_s: float = _p(1.0, 'A track in the camera view not seen for this long is '
                                  'dropped [s].', 0.05, 60.0)
    memory_s: float = _p(30.0, 'A track out of the camera view is kept this long [s].', 0.1, 3600.0)
    camera_x_m: float = _p(0.16, 'Camera position ahead of base_link (for the view model) [m].',
                           -1.0, 1.0)
    camera_fov_rad: float = _p(1.05, 'Horizontal field of view of the camera [rad].', 0.1, 6.28)
    camera_min_range_m: float = _p(0.4, 'Nearest floor distance the camera sees [m].', 0.0, 10.0)
    camera_max_range_m: float = _p(2.5, 'Farthest distance the detector reports [m].', 0.1, 50.0)

    # Tracks and prediction (issue 17).
    track_position_sigma_m: float = _p(0.02, 'Standard deviation of a detected position, the '
                                       "measurement noise of the tracks' constant-velocity "
                                       'filter (doubled for truncated blobs, grows for weak '
                                       'ones) [m].', 0.001, 1.0)
    track_accel_sigma_mps2: float = _p(0.1, 'Standard deviation of the unmodelled acceleration '
                                       "of a tracked object (the filter's process noise) "
                                       '[m/s^2].', 0.0, 20.0)
    track_moving_speed_mps: float = _p(0.04, 'A track counts as moving when the straight-line '
                                       'fit of its last second of positions is faster than this '
                                       'and than track_moving_enter_sd standard deviations of '
                                       'the fit; then its filtered velocity predicts where it '
                                       'will be [m/s].', 0.0, 5.0)
    track_moving_enter_sd: float = _p(4.5, 'Standard deviations of the fitted speed a static '
                                      'track must exceed to become moving (Rayleigh false alarm '
                                      'exp(-k^2/2) per update: 0.22 % at 3.5, 4e-5 at 4.5); it '
                                      'stays moving down to 2.', 2.0, 10.0)
    caution_s: float = _p(30.0, 'Caution lasts this long after a track was confirmed moving: '
                          'unseen static tracks grow, since they may have moved too [s].',
                          0.0, 600.0)
    caution_confirm_s: float = _p(1.0, 'A track confirms motion (starts caution) once moving '
                                  'for this long [s] ...', 0.0, 10.0)
    caution_confirm_m: float = _p(0.3, '... and this far from where it was first seen (a static '
                                  "object whose fit drifts with the view does not travel) [m].",
                                  0.0, 10.0)
    caution_after_s: float = _p(0.5, 'Under caution, a static track out of sight for longer than '
                                'this starts to grow [s].', 0.0, 60.0)
    caution_speed_mps: float = _p(0.1, 'Under caution, an unseen static track grows this fast '
                                  '[m/s] ...', 0.0, 5.0)
    caution_max_m: float = _p(0.25, '... up to this much [m].', 0.0, 5.0)
    track_max_speed_mps: float = _p(1.5, 'Velocity-consistency gate: a detection that would '
                                    'make a track move faster than this since its last '
                                    'detection starts a new track; estimates are clamped to it '
                                    '[m/s].', 0.05, 20.0)
    track_coast_s: float = _p(1.0, 'A moving track is extrapolated at most this long past its '
                              'last detection, then held [s].', 0.0, 10.0)
    track_slide_s: float = _p(8.0, 'A moving track held after track_coast_s may also have '
                              'walked on: the navigator and the braking guard avoid a chain '
                              'of its circles along its velocity, up to where it would be '
                              'this long after its last detection, and the robot does not back '
                              'towards it (dropped once the camera sees any of it empty); '
                              '0 = off [s].', 0.0, 60.0)
    keep_right_m: float = _p(0.1, 'A moving obstacle on the robot\'s way (coming at it or '
                             'going ahead, not crossing to its right) is avoided as if this '
                             'much wider on the robot\'s left, so the robot passes it on its '
                             'right, not on whichever side detection noise favours; 0 = off '
                             '[m].', 0.0, 1.0)
    prediction_horizon_s: float = _p(1.5, 'The navigator avoids the area a moving obstacle '
                                     'sweeps over this time (one circle around its predicted '
                                     'path); the safety filter uses the stopping horizon '
                                     'safety_reaction_s + max_speed_mps/max_accel_mps2 [s].',
                                     0.0, 10.0)
    max_tracks: int = _p(64, 'Most obstacle tracks kept; beyond it the tracks farthest from the '
                         'robot are dropped (reported in the status detail and diagnostics).',
                         1, 10000)
    max_frame_obstacles: int = _p(48, 'More obstacle detections than this in one frame are '
                                  'merged, conservatively, into at most this many larger '
                                  'obstacles (one circle around the blobs of each grid cell).',
                                  1, 10000)
    unknown_radius_m: float = _p(0.15, 'Radius given to an obstacle reported with a NaN, '
                                 'infinite or negative radius (kept, not dropped: it says '
                                 'something is there) [m].', 0.0, 2.0)

    # Search, seen space, boundary (issue 12).
    search_enabled: bool = _p(True, 'With no target known (at start, or lost), turn in place to '
                              'look for it (state SEARCHING); off: wait in IDLE.')
    search_turn_rate_radps: float = _p(0.8, 'Yaw rate of the search turn [rad/s] (the camera '
                                       'needs ~0.1 rad per frame or less to detect).', 0.05, 5.0)
    search_max_angle_rad: float = _p(6.2832, 'Turn at most this far looking for the target, then '
                                     'stop with "searched N deg: no target in view" (2*pi = a '
                                     'full turn) [rad].', 0.1, 62.9)
    search_on_target_lost: bool = _p(True, 'A lost target (in view but not seen for '
                                     'target_timeout_s, or forgotten) starts a search instead '
                                     'of stopping in TARGET_LOST.')
    look_before_move: bool = _p(True, 'Translate only through floor the camera has observed '
                                'free (the footprint swept over the stopping distance); turn to '
                                'look first where it has not.')
    seen_cell_m: float = _p(0.04, 'Cell size of the observed-floor memory [m].', 0.01, 0.5)
    seen_window_m: float = _p(8.0, 'Side of the square observed-floor memory kept around the '
                              'robot [m] (memory: (side/cell)^2 x 4 bytes).', 1.0, 100.0)
    seen_memory_s: float = _p(120.0, 'Observed floor counts as free for this long [s].',
                              0.5, 3600.0)
    seen_object_radius_m: float = _p(0.1, 'Largest radius of an obstacle that may stand on '
                                     'unobserved floor; the swept footprint is widened by it '
                                     '(>= obstacle radius + half a cell diagonal) [m].',
                                     0.0, 1.0)
    seen_start_free_m: float = _p(0.65, 'Floor within this distance of the first pose counts '
                                  'as observed free: the camera cannot observe its blind zone '
                                  '(camera_x_m + camera_min_range_m = 0.56 m, plus margins), so '
                                  'no obstacle centre may be there when the robot is put down '
                                  '[m].', 0.0, 5.0)
    boundary_frame: str = _p('none', 'Frame of the boundary rectangle: none (no boundary), '
                             'world (the world file frame, with boundary_start_* the start pose '
                             'in it) or odom.', choices=('none', 'world', 'odom'))
    boundary_x_min_m: float = _p(0.0, 'Boundary rectangle: smallest x [m].', -1000.0, 1000.0)
    boundary_x_max_m: float = _p(3.0, 'Boundary rectangle: largest x [m].', -1000.0, 1000.0)
    boundary_y_min_m: float = _p(0.0, 'Boundary rectangle: smallest y [m].', -1000.0, 1000.0)
    boundary_y_max_m: float = _p(2.0, 'Boundary rectangle: largest y [m].', -1000.0, 1000.0)
    boundary_start_x_m: float = _p(0.0, "Robot's start x in the boundary's world frame "
                                   '(boundary_frame world) [m].', -1000.0, 1000.0)
    boundary_start_y_m: float = _p(0.0, "Robot's start y in the boundary's world frame "
                                   '(boundary_frame world) [m].', -1000.0, 1000.0)
    boundary_start_yaw_rad: float = _p(0.0, "Robot's start yaw in the boundary's world frame "
                                       '(boundary_frame world) [rad].', -3.1416, 3.1416)
    boundary_world_file: str = _p('', 'World file (apf_common format) whose arena is the '
                                  'boundary, with its start pose as the origin of odom (what '
                                  'the simulation launch passes); empty: use boundary_frame.',
                                  read_only=True)
    boundary_margin_m: float = _p(0.05, "Clearance the robot's circle keeps to the boundary [m] "
                                  '(covers odometry drift).', 0.0, 1.0)

    # Output.
    markers_rate_hz: float = _p(5.0, 'Rate of /apf/markers (0 = off) [Hz].', 0.0, 50.0)
    status_rate_hz: float = _p(10.0, 'Rate of /apf/status [Hz]; a change of state or of what '
                               'the detail says (its words, not its numbers) is published at '
                               'once.', 0.1, 200.0)

    # Frames (read-only).
    odom_frame: str = _p('odom', 'Fixed frame of the world model and markers.', read_only=True)
    base_frame: str = _p('base_link', 'Robot frame of detections and commands.', read_only=True)

    # ------------------------------------------------------------------ validation
    def cross_errors(self) -> list[str]:
        """The rules between fields, each naming the parameters and what to change."""
        errs: list[str] = []
        if self.alpha == self.beta and (self.method == 'sun' or self.component_scaling):
            errs.append(f'alpha == beta ({self.alpha}): the component scaling cannot turn the '
                        'repulsion; choose different values')
        if self.min_speed_mps > self.max_speed_mps:
            errs.append(f'min_speed_mps ({self.min_speed_mps}) > max_speed_mps '
                        f'({self.max_speed_mps})')
        if self.camera_min_range_m >= self.camera_max_range_m:
            errs.append(f'camera_min_range_m ({self.camera_min_range_m}) must be below '
                        f'camera_max_range_m ({self.camera_max_range_m})')
        if self.input_timeout_s <= 1.0 / self.rate_hz:
            errs.append(f'input_timeout_s ({self.input_timeout_s}) must exceed one control period '
                        f'(1/rate_hz = {1.0 / self.rate_hz:.3f} s)')
        if self.obstacle_forget_s > self.memory_s:
            errs.append(f'obstacle_forget_s ({self.obstacle_forget_s}) > memory_s '
                        f'({self.memory_s})')
        if self.pose_history_s < self.input_timeout_s:
            errs.append(f'pose_history_s ({self.pose_history_s}) must cover input_timeout_s '
                        f'({self.input_timeout_s}) so every fresh detection can be placed')
        # Search, seen space, boundary (issue 12).
        if self.seen_window_m < 2.0 * (self.camera_max_range_m + self.camera_x_m) + \
                4.0 * self.seen_cell_m:
            errs.append(f'seen_window_m ({self.seen_window_m}) must hold the camera view on '
                        f'both sides: at least 2 x (camera_max_range_m + camera_x_m) + 4 cells')
        if self.seen_window_m / self.seen_cell_m > 2000.0:
            errs.append(f'seen_window_m / seen_cell_m = {self.seen_window_m / self.seen_cell_m:.0f}'
                        ' cells per side > 2000 (memory and time): use larger cells')
        blind = self.camera_x_m + self.camera_min_range_m + 0.03 + self.seen_cell_m
        if self.look_before_move and self.seen_start_free_m < blind:
            errs.append(f'seen_start_free_m ({self.seen_start_free_m}) must reach the nearest '
                        f'floor the camera can observe (camera_x_m + camera_min_range_m + 0.03 + '
                        f'seen_cell_m = {blind:.3f} m), else the robot can never leave its start')
        from apf_planner_ros.planner.boundary import boundary_errors  # noqa: PLC0415 (cycle)

        errs.extend(boundary_errors(self))
        return errs

    # ------------------------------------------------------------------ conversions
    def apf(self) -> ApfParams:
        """The force model's parameters (metres)."""
        return ApfParams(xi=self.xi, eta=self.eta, rho0=self.influence_radius_m, kappa=self.kappa_m,
                         alpha=self.alpha, beta=self.beta, robot_radius=self.robot_radius_m,
                         component_scaling=self.component_scaling)

    @property
    def period_s(self) -> float:
        """Control period [s]."""
        return 1.0 / self.rate_hz


def param_specs() -> list[ParamSpec]:
    """One spec per :class:`PlannerParams` field, in declaration order."""
    return PlannerParams.specs()
