# The example world of docs/CONTRACTS.md. Coordinates in the world frame [m]; world = start ∘ odom.
arena: {x_min: 0.0, x_max: 3.0, y_min: 0.0, y_max: 2.0}
start: [0.3, 0.3, 0.785]          # x, y, yaw [rad]
target: [2.0, 1.5, 0.05, 0.20]    # x, y, radius, height (red cylinder)
obstacles:                        # x, y, radius, height (green cylinders)
  - [1.5, 1.1, 0.06, 0.20]
floor: {color_bgr: [150, 150, 150], texture: checker, tile_m: 0.25}
lighting: {brightness: 1.0}
