# Cluttered arena: five obstacles staggered left and right of the start-target line, every gap
# between them at least 0.75 m (robot 0.32 x 0.36 m, influence 0.8 m: the fields overlap).
arena: {x_min: 0.0, x_max: 3.0, y_min: 0.0, y_max: 2.0}
start: [0.30, 1.00, 0.0]
target: [2.60, 1.10, 0.10, 0.30]    # red cylinder 0.20 m wide, 0.30 m tall: visible past an obstacle in line
obstacles:
  - [0.90, 0.55, 0.05, 0.20]
  - [1.15, 1.50, 0.05, 0.20]
  - [1.60, 0.80, 0.05, 0.20]
  - [2.05, 1.55, 0.05, 0.20]
  - [2.35, 0.45, 0.05, 0.20]
floor: {color_bgr: [150, 150, 150], texture: checker, tile_m: 0.25}
lighting: {brightness: 1.0}
