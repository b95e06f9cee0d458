# Several obstacles between start and target, one just off the straight line.
arena: {x_min: 0.0, x_max: 4.0, y_min: 0.0, y_max: 3.0}
start: [0.3, 0.4, 0.6]
target: [3.5, 2.5, 0.05, 0.20]
obstacles:
  - [1.3, 1.1, 0.08, 0.20]
  - [2.0, 1.4, 0.06, 0.20]
  - [2.4, 2.2, 0.07, 0.25]
  - [2.9, 1.7, 0.05, 0.20]
floor: {color_bgr: [140, 150, 155], texture: checker, tile_m: 0.30}
lighting: {brightness: 0.9}
