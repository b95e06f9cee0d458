# Issue 12: an obstacle beside the start, outside the camera's ±30° view (67° left, 0.73 m), and
# the target on that side just behind it: the straight way to the target runs through the
# obstacle. The planner must look before it moves, see it and go round.
arena: {x_min: 0.0, x_max: 3.0, y_min: 0.0, y_max: 2.0}
start: [0.50, 0.45, 0.0]
target: [1.00, 1.75, 0.05, 0.20]
obstacles:
  - [0.78, 1.12, 0.06, 0.20]
floor: {color_bgr: [150, 150, 150], texture: checker, tile_m: 0.25}
lighting: {brightness: 1.0}
