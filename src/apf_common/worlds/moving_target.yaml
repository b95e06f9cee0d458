# Issue 17: the target walks away during the run. It stands at (2.3, 0.9) until world time 6 s
# (docs/CONTRACTS.md), then moves 0.5 m to (2.3, 1.4) at 0.1 m/s and stops there. The robot
# follows it, arrives when it stops (REACHED re-arms when it moves again). One static obstacle
# beside the way.
arena: {x_min: 0.0, x_max: 3.0, y_min: 0.0, y_max: 2.0}
start: [0.35, 0.9, 0.0]
target: {at: [2.3, 0.9], radius: 0.10, height: 0.30, path: [[2.3, 1.4]], speed: 0.1,
         start_s: 6.0}
obstacles:
  - [1.3, 0.45, 0.06, 0.20]
floor: {color_bgr: [150, 150, 150], texture: checker, tile_m: 0.25}
lighting: {brightness: 1.0}
