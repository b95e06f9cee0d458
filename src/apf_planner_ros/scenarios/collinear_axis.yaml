# Axis-aligned collinear case: start (0, 0), obstacle (40, 0), goal (50, 0). The repulsion is
# parallel to the X axis, so scaling X and Y by (1 + alpha), (1 + beta) cannot rotate it: sun is
# trapped like khatib; robust goes round.
name: collinear_axis
description: robot, obstacle and goal collinear along the X axis (traps sun)
start: [0.0, 0.0]
goal: [50.0, 0.0]
obstacles: [[40.0, 0.0, 0.0]]
params: {xi: 0.01, eta: 100.0, rho0: 30.0, kappa: 80.0, alpha: 0.5, beta: -0.5, robot_radius: 0.0}
sim: {step: 0.5, goal_tolerance: 0.5, max_steps: 2000}
