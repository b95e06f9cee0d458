# Paper Fig. 4, "goal unreachable": goal (50,50), one obstacle (38,40) whose 30-unit influence covers
# the goal. Khatib's field stops short of the goal / oscillates; sun and robust reach it.
# Scale: 1 paper unit = 0.8/30 m = 0.02667 m (the paper's rho0 = 30 becomes the robot's 0.8 m influence
# distance; every distance of the scene scales alike, so its geometry is the paper's).
# Paper start (0,0) -> world (0.30, 0.25); the paper's goal (50,50) -> (1.633, 1.583), 1.886 m away.
# Start yaw 0.436 rad (25 deg): the target is 20 deg left of the camera axis (inside its +-30 deg view),
# and the start-goal line lies at 20 deg in odom (= the frame the planner computes forces in).
arena: {x_min: 0.0, x_max: 3.0, y_min: 0.0, y_max: 2.0}
start: [0.30, 0.25, 0.436]
target: [1.633, 1.583, 0.10, 0.30]    # red cylinder 0.20 m wide, 0.30 m tall: visible past an obstacle in line
obstacles:
  - [1.313, 1.317, 0.05, 0.20]   # paper (38,40); 0.34 m from the target
floor: {color_bgr: [150, 150, 150], texture: checker, tile_m: 0.25}
lighting: {brightness: 1.0}
