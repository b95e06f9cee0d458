# The real robot's scale [m]: the planner node's parameters (rho0 0.8 m, robot radius 0.24 m)
# in a 3 m x 2 m arena, one green cylinder (radius 0.06 m) on the start-goal line, kinematic mode
# (0.25 m/s, 0.5 m/s^2, 20 Hz). Shows that robust is scale-free.
name: robot_arena
description: metres, kinematic mode, obstacle on the start-goal line
start: [0.3, 0.3]
goal: [2.0, 1.5]
obstacles: [[1.15, 0.9, 0.06]]
params: {xi: 1.0, eta: 0.002, rho0: 0.8, kappa: 1.0, alpha: 0.5, beta: -0.5, robot_radius: 0.24}
sim: {mode: kinematic, max_speed: 0.25, max_accel: 0.5, dt: 0.05, goal_tolerance: 0.05,
      max_steps: 2000, step: 0.0125}
