# Paper Fig. 9 ("local minimum"): start, obstacle and goal on the diagonal y = x.
# Goal (50, 50), obstacle (40, 40) and rho0, eta, kappa are the paper's; start (0, 0), xi, step
# are our choice. The diagonal is exact in floating point, so only the world-frame component
# scaling of sun (alpha != beta) can turn the repulsion off the line.
name: paper_fig9
description: robot, obstacle and goal collinear on the diagonal
start: [0.0, 0.0]
goal: [50.0, 50.0]
obstacles: [[40.0, 40.0, 0.0]]
params: {xi: 0.01, eta: 100.0, rho0: 30.0, kappa: 80.0, alpha: 0.5, beta: -0.5, robot_radius: 0.0}
sim: {step: 0.5, goal_tolerance: 0.5, max_steps: 2000}
