# detector_node defaults (load with --ros-args --params-file detector.yaml). Regenerate the HSV
# part for your camera and lighting with: python -m apf_vision.tune IMAGE --out my.yaml
/**/detector_node:
  ros__parameters:
    red_hue_low_max: 10       # red = hue 0..10 or 168..179 (OpenCV hue 0..179 wraps at red)
    red_hue_high_min: 168
    red_sat_min: 110
    red_val_min: 50
    green_hue_min: 40
    green_hue_max: 85
    green_sat_min: 90
    green_val_min: 40
    open_ksize: 3             # [px]
    close_ksize: 3            # [px]
    min_area_px: 40           # [px^2]
    downscale: 4              # coarse search pass on a 4x smaller image
    max_objects: 32           # blobs examined per frame (the largest); more = a clipped frame
    min_radius_m: 0.01
    max_radius_m: 0.5
    default_radius_m: 0.06
    max_range_m: 6.0
    min_confidence: 0.1
    camera_x_m: 0.16          # camera at the robot's front
    camera_y_m: 0.0
    camera_height_m: 0.25
    camera_pitch_rad: 0.35    # looking down
    camera_yaw_rad: 0.0
    camera_info_url: ''
    publish_debug_image: true
    debug_image_max_rate_hz: 5.0
    num_threads: 1
