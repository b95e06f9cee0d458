# Paper Fig. 10 ("multiple obstacles"): Fig. 9's scene plus obstacles (15, 18), (30, 35), (52, 53).
name: paper_fig10
description: Fig. 9 plus three more point obstacles, one of them close to the goal
start: [0.0, 0.0]
goal: [50.0, 50.0]
obstacles: [[40.0, 40.0, 0.0], [15.0, 18.0, 0.0], [30.0, 35.0, 0.0], [52.0, 53.0, 0.0]]
params: {xi: 0.01, eta: 100.0, rho0: 30.0, kappa: 80.0, alpha: 0.5, beta: -0.5, robot_radius: 0.0}
sim: {step: 0.5, goal_tolerance: 0.5, max_steps: 2000}
