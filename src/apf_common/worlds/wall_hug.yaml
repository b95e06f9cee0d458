# Issue 12: the shortest way round the obstacle passes between it and the lower wall, where the
# robot does not fit (0.44 m of floor for its 0.49 m circle): without the arena as a boundary the
# planner takes it and the footprint leaves the arena. With it, the robot goes round above.
arena: {x_min: 0.0, x_max: 3.0, y_min: 0.0, y_max: 2.0}
start: [0.40, 0.50, 0.0]
target: [2.55, 0.50, 0.05, 0.20]
obstacles:
  - [1.45, 0.56, 0.06, 0.20]
floor: {color_bgr: [150, 150, 150], texture: checker, tile_m: 0.25}
lighting: {brightness: 1.0}
