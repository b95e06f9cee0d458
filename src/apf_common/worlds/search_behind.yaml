# Issue 12: the target is behind the start. The camera (±30°) does not see it: the planner turns
# in place (SEARCHING) until it does, then drives (MOVING) round the obstacle to it (REACHED).
arena: {x_min: 0.0, x_max: 3.0, y_min: 0.0, y_max: 2.0}
start: [2.30, 1.00, 0.0]            # facing the right wall, back to the target
target: [0.60, 1.05, 0.05, 0.20]
obstacles:
  - [1.45, 1.25, 0.05, 0.20]
floor: {color_bgr: [150, 150, 150], texture: checker, tile_m: 0.25}
lighting: {brightness: 1.0}
