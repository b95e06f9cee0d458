# Default camera in the format camera_calibration writes: 640x480, 60 deg horizontal FOV, no
# distortion. Replace with your camera's calibration (camera_info_url:=file:///path/to/it.yaml).
image_width: 640
image_height: 480
camera_name: apf_camera
camera_matrix:
  rows: 3
  cols: 3
  data: [554.2562584220407, 0.0, 319.5, 0.0, 554.2562584220407, 239.5, 0.0, 0.0, 1.0]
distortion_model: plumb_bob
distortion_coefficients:
  rows: 1
  cols: 5
  data: [0.0, 0.0, 0.0, 0.0, 0.0]
rectification_matrix:
  rows: 3
  cols: 3
  data: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
projection_matrix:
  rows: 3
  cols: 4
  data: [554.2562584220407, 0.0, 319.5, 0.0, 0.0, 554.2562584220407, 239.5, 0.0, 0.0, 0.0, 1.0, 0.0]
