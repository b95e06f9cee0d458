# Issue 17: two obstacles whose tracks cross. From world time 0.5 s (docs/CONTRACTS.md) one walks
# from (1.35, 0.55) to (1.95, 1.55), the other from (1.95, 0.55) to (1.35, 1.55), both at
# 0.12 m/s: they meet at (1.65, 1.05) at about world time 5.4 s, on the straight path of the robot
# (start (0.3, 1.0), target (2.6, 1.0)), in its camera's view, and stand at their ends. The
# world model must keep two tracks (not one, not swapped); the robot waits or goes round.
arena: {x_min: 0.0, x_max: 3.0, y_min: 0.0, y_max: 2.0}
start: [0.3, 1.0, 0.0]
target: [2.6, 1.0, 0.10, 0.30]
obstacles:
  - {at: [1.35, 0.55], radius: 0.06, height: 0.2, path: [[1.95, 1.55]], speed: 0.12, start_s: 0.5}
  - {at: [1.95, 0.55], radius: 0.06, height: 0.2, path: [[1.35, 1.55]], speed: 0.12, start_s: 0.5}
floor: {color_bgr: [150, 150, 150], texture: checker, tile_m: 0.25}
lighting: {brightness: 1.0}
