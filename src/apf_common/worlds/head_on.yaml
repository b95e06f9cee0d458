# Issue 17: an obstacle coming head-on at 0.1 m/s along the straight path from (0.35, 1.0) to the
# target at (2.6, 1.0): it starts at (2.0, 1.0) at world time 1.0 s (docs/CONTRACTS.md) and
# walks towards the start until x = 0.9, then stands. The robot must step aside.
arena: {x_min: 0.0, x_max: 3.0, y_min: 0.0, y_max: 2.0}
start: [0.35, 1.0, 0.0]
target: [2.6, 1.0, 0.10, 0.30]
obstacles:
  - {at: [2.0, 1.0], radius: 0.06, height: 0.2, path: [[0.9, 1.0]], speed: 0.1, start_s: 1.0}
floor: {color_bgr: [150, 150, 150], texture: checker, tile_m: 0.25}
lighting: {brightness: 1.0}
