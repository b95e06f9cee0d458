# Axis-aligned collinear case (the paper's Sec. 4 experiment): start, obstacle and target on the
# x axis of odom (start yaw 0). The repulsion is then parallel to X, so Sun's component scaling
# (1+alpha, 1+beta) cannot turn it: method sun is trapped in a local minimum; robust escapes.
# Same scale as the paper scenes: target 70.7 units (1.886 m) ahead, obstacle at 80 % of the way.
# The target (0.20 m wide) is wider than the obstacle (0.10 m), so the camera sees it on both sides.
arena: {x_min: 0.0, x_max: 3.0, y_min: 0.0, y_max: 2.0}
start: [0.35, 1.0, 0.0]
target: [2.236, 1.0, 0.10, 0.30]    # red cylinder 0.20 m wide, 0.30 m tall: visible past an obstacle in line
obstacles:
  - [1.859, 1.0, 0.05, 0.20]     # on the line, 0.377 m before the target
floor: {color_bgr: [150, 150, 150], texture: checker, tile_m: 0.25}
lighting: {brightness: 1.0}
