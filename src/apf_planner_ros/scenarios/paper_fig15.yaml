# Paper Fig. 15 ("comparison of three methods"): alpha and beta applied to krogh and sfeir too
# (component_scaling: true) in the collinear scene of Fig. 9; compare the path lengths of sun,
# krogh and sfeir. The paper's Fig. 15 is a robot experiment whose scene is not given; we reuse
# Fig. 9's scene in the paper's units.
name: paper_fig15
description: Fig. 9 scene with component scaling applied to every model
start: [0.0, 0.0]
goal: [50.0, 50.0]
obstacles: [[40.0, 40.0, 0.0]]
params: {xi: 0.01, eta: 100.0, rho0: 30.0, kappa: 80.0, alpha: 0.5, beta: -0.5, robot_radius: 0.0,
         component_scaling: true}
sim: {step: 0.5, goal_tolerance: 0.5, max_steps: 2000}
