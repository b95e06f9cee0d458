# Issue 17: an obstacle crossing the straight path at 0.2 m/s. The robot drives from (0.35, 1.0)
# along +x to the target at (2.6, 1.0); a green cylinder stands at (1.6, 0.55), in the camera's
# view at the start, until world time 2.0 s (docs/CONTRACTS.md: 0 = the first /odom), then
# crosses the robot's line at 0.2 m/s (at y = 1.0 about 2.3 s later) and stops at (1.6, 1.85).
# The robot must yield and pass behind it.
arena: {x_min: 0.0, x_max: 3.0, y_min: 0.0, y_max: 2.0}
start: [0.35, 1.0, 0.0]
target: [2.6, 1.0, 0.10, 0.30]
obstacles:
  - {at: [1.6, 0.55], radius: 0.06, height: 0.2, path: [[1.6, 1.85]], speed: 0.2, start_s: 2.0}
floor: {color_bgr: [150, 150, 150], texture: checker, tile_m: 0.25}
lighting: {brightness: 1.0}
