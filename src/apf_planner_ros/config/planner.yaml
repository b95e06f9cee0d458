# planner_node defaults for the real robot (metres, seconds, radians).
# Body 0.32 x 0.36 m -> robot_radius_m 0.245 (>= half the diagonal 0.241: turning in place is
# safe); influence 0.8 m as in the paper's real experiment. xi/eta are the paper's (0.01, 100 at rho0 = 30 units) scaled to
# metres: eta/xi scales with length^4, kappa with length (80 units -> 2.13 m).
# Camera view model (fov/range/offset) must match the detector: ~60 deg, 0.4-2.5 m.
# Load with: planner_node --ros-args --params-file config/planner.yaml
/**/planner_node:
  ros__parameters:
    rate_hz: 20.0
    react_to_detections: true
    method: 'robust'
    drive_mode: 'holonomic'
    xi: 1.0
    eta: 0.005
    influence_radius_m: 0.8
    kappa_m: 2.13
    alpha: 0.5
    beta: -0.5
    component_scaling: false
    apf_frame_yaw_rad: 0.0
    robot_radius_m: 0.245
    max_speed_mps: 0.25
    min_speed_mps: 0.03
    max_accel_mps2: 0.5
    max_angular_radps: 1.5
    max_angular_accel_radps2: 4.0
    heading_gain: 2.0
    slow_down_radius_m: 0.4
    travel_view_offset_rad: 0.2
    blind_speed_factor: 0.6
    guard_margin_m: 0.03
    safety_margin_m: 0.05
    safety_reaction_s: 0.2
    goal_tolerance_m: 0.05
    stop_at_target_surface: true
    input_timeout_s: 0.5
    target_timeout_s: 2.0
    min_confidence: 0.1
    pose_history_s: 2.0
    max_pose_extrapolation_s: 0.15
    association_gate_m: 0.15
    smoothing: 0.35
    obstacle_forget_s: 1.0
    memory_s: 30.0
    camera_x_m: 0.16
    camera_fov_rad: 1.05
    camera_min_range_m: 0.4
    camera_max_range_m: 2.5
    # Tracks and prediction (issue 17).
    track_position_sigma_m: 0.02
    track_accel_sigma_mps2: 0.1
    track_moving_speed_mps: 0.04
    track_moving_enter_sd: 4.5
    caution_s: 30.0
    caution_confirm_s: 1.0
    caution_confirm_m: 0.3
    caution_after_s: 0.5
    caution_speed_mps: 0.1
    caution_max_m: 0.25
    track_max_speed_mps: 1.5
    track_coast_s: 1.0
    track_slide_s: 8.0
    keep_right_m: 0.1
    prediction_horizon_s: 1.5
    max_tracks: 64
    max_frame_obstacles: 48
    unknown_radius_m: 0.15
    # Search, seen space, boundary (issue 12).
    search_enabled: true
    search_turn_rate_radps: 0.8
    search_max_angle_rad: 6.2832
    search_on_target_lost: true
    look_before_move: true
    seen_cell_m: 0.04
    seen_window_m: 8.0
    seen_memory_s: 120.0
    seen_object_radius_m: 0.1
    seen_start_free_m: 0.65
    boundary_frame: 'none'
    boundary_x_min_m: 0.0
    boundary_x_max_m: 3.0
    boundary_y_min_m: 0.0
    boundary_y_max_m: 2.0
    boundary_start_x_m: 0.0
    boundary_start_y_m: 0.0
    boundary_start_yaw_rad: 0.0
    boundary_world_file: ''
    boundary_margin_m: 0.05
    markers_rate_hz: 5.0
    status_rate_hz: 10.0          # /apf/status; a change of state or of the detail's words at once
    odom_frame: 'odom'
    base_frame: 'base_link'
