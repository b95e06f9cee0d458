# Paper Fig. 4 ("goal unreachable"): the goal lies inside the obstacle's influence distance.
# Goal (50, 50), obstacle (38, 40), rho0 = 30, eta = 100, kappa = 80 are the paper's; the paper
# gives no xi, step or start: start (0, 0), xi = 0.005, step = goal_tolerance = 0.5 make khatib
# settle 1.27 short of the goal (with xi = 0.01 it settles 0.55 short; see docs/core.md).
name: paper_fig4
description: goal inside the influence of an obstacle (goal unreachable for khatib)
start: [0.0, 0.0]
goal: [50.0, 50.0]
obstacles: [[38.0, 40.0, 0.0]]
params: {xi: 0.005, eta: 100.0, rho0: 30.0, kappa: 80.0, alpha: 0.5, beta: -0.5, robot_radius: 0.0}
sim: {step: 0.5, goal_tolerance: 0.5, max_steps: 2000}
