# Issue 12: no red target anywhere. The planner searches a full turn, then stops with
# "searched 360°: no target in view" and exactly one zero command.
arena: {x_min: 0.0, x_max: 3.0, y_min: 0.0, y_max: 2.0}
start: [1.50, 1.00, 0.0]
obstacles:
  - [2.30, 1.30, 0.05, 0.20]
  - [0.70, 0.60, 0.05, 0.20]
floor: {color_bgr: [150, 150, 150], texture: checker, tile_m: 0.25}
lighting: {brightness: 1.0}
