# Issue 17: two obstacles whose tracks cross, beyond the target, in the camera's view while the
# robot drives to it (start (0.3, 0.9), target (1.9, 0.9)). From world time 1.0 s
# (docs/CONTRACTS.md) one walks from (2.35, 0.6) to (2.85, 1.5), the other from (2.85, 0.6) to
# (2.35, 1.5), both at 0.12 m/s: they meet at (2.6, 1.05) at about world time 5.3 s and stand at
# their ends. The world model must keep two tracks (not one for both, not split).
arena: {x_min: 0.0, x_max: 3.0, y_min: 0.0, y_max: 2.0}
start: [0.3, 0.9, 0.0]
target: [1.9, 0.9, 0.10, 0.30]
obstacles:
  - {at: [2.35, 0.6], radius: 0.06, height: 0.2, path: [[2.85, 1.5]], speed: 0.12, start_s: 1.0}
  - {at: [2.85, 0.6], radius: 0.06, height: 0.2, path: [[2.35, 1.5]], speed: 0.12, start_s: 1.0}
floor: {color_bgr: [150, 150, 150], texture: checker, tile_m: 0.25}
lighting: {brightness: 1.0}
