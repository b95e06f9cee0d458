# Cluttered arena: six obstacles between start and target, gaps of at least 0.5 m (robot 0.36 m wide).
arena: {x_min: 0.0, x_max: 3.0, y_min: 0.0, y_max: 2.0}
start: [0.30, 1.00, 0.0]
target: [2.60, 1.10, 0.05, 0.20]
obstacles:
  - [0.95, 0.55, 0.05, 0.20]
  - [1.00, 1.45, 0.05, 0.20]
  - [1.45, 0.95, 0.05, 0.20]
  - [1.90, 0.45, 0.05, 0.20]
  - [1.95, 1.60, 0.05, 0.20]
  - [2.20, 0.85, 0.05, 0.20]
floor: {color_bgr: [150, 150, 150], texture: checker, tile_m: 0.25}
lighting: {brightness: 1.0}
