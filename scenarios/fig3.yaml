# Fig. 3 of the paper: five robots, goals at the origin (x_i(t_f) = 0), point robots.
# Only robots 1 and 4 start at vertices of conv{+-z_i}, so the optimal plan has eta = 2 steps
# and the other three robots do not change it.
name: fig3
robots:
  - {name: r1, start: [2.0, 0.5], goal: [0.0, 0.0], radius: 0.0}
  - {name: r2, start: [1.0, 0.8], goal: [0.0, 0.0], radius: 0.0}
  - {name: r3, start: [0.3, 1.0], goal: [0.0, 0.0], radius: 0.0}
  - {name: r4, start: [-0.5, 2.0], goal: [0.0, 0.0], radius: 0.0}
  - {name: r5, start: [-0.2, -0.6], goal: [0.0, 0.0], radius: 0.0}
planner:
  time_limit: 5.0
  seed: 0
