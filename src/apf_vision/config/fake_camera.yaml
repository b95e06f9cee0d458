# fake_camera_node defaults; world_file '' = share/apf_common/worlds/default.yaml.
/**/fake_camera_node:
  ros__parameters:
    world_file: ''
    fps: 15.0
    width: 640
    height: 480
    hfov_deg: 60.0
    camera_info_url: ''
    camera_x_m: 0.16
    camera_y_m: 0.0
    camera_height_m: 0.25
    camera_pitch_rad: 0.35
    camera_yaw_rad: 0.0
    noise_sigma: 0.0          # try 5.0 for a hard test
    brightness: 1.0           # 0.7 .. 1.3
    blur_ksize: 0             # 3 for a slightly soft image
    seed: 0
    world_start_s: 0.0        # world time 0 [s, ROS time]; 0 = the first /odom stamp
    odom_extrapolation_max_s: 0.08   # a frame shows at most this past the newest /odom [s] (25 Hz odom)
    render_ahead_max_s: 0.01         # render the instant ~one render time ahead, publish at it [s]
    odom_stale_s: 0.5         # no /odom this long: the base stands, frames show now again [s]
    num_threads: 1
