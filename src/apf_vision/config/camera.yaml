# camera_node defaults for a USB camera.
/**/camera_node:
  ros__parameters:
    device: '0'               # index, /dev/videoN or a video file
    width: 640
    height: 480
    fps: 30.0
    frame_id: camera_optical
    camera_info_url: ''       # e.g. file:///home/robot/.ros/camera_info/apf_camera.yaml
    default_hfov_deg: 60.0
    reopen_period_s: 1.0
    autostart: true           # false: a lifecycle manager configures/activates
