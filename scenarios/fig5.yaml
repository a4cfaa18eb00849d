# Fig. 5 of the paper: n = 10 robots at vertices of a regular polygon,
# z_i = r (cos(i pi/n - pi/2), sin(i pi/n - pi/2)), i = 1..n, r = 1, goals at the origin
# (the boundary conditions x_i(t_f) = 0 of problem (1)-(2)); point robots.
# conv{+-z_i} is a regular 2n-gon: eta = n = 10 steps, cost r n sin(pi / 2n).
name: fig5
robots:
  - {name: r1, start: [0.30901699437494745, -0.9510565162951535], goal: [0.0, 0.0], radius: 0.0}
  - {name: r2, start: [0.5877852522924731, -0.8090169943749475], goal: [0.0, 0.0], radius: 0.0}
  - {name: r3, start: [0.8090169943749475, -0.5877852522924731], goal: [0.0, 0.0], radius: 0.0}
  - {name: r4, start: [0.9510565162951535, -0.3090169943749474], goal: [0.0, 0.0], radius: 0.0}
  - {name: r5, start: [1.0, 0.0], goal: [0.0, 0.0], radius: 0.0}
  - {name: r6, start: [0.9510565162951535, 0.3090169943749474], goal: [0.0, 0.0], radius: 0.0}
  - {name: r7, start: [0.8090169943749475, 0.5877852522924731], goal: [0.0, 0.0], radius: 0.0}
  - {name: r8, start: [0.5877852522924731, 0.8090169943749475], goal: [0.0, 0.0], radius: 0.0}
  - {name: r9, start: [0.30901699437494745, 0.9510565162951535], goal: [0.0, 0.0], radius: 0.0}
  - {name: r10, start: [0.0, 1.0], goal: [0.0, 0.0], radius: 0.0}
planner:
  time_limit: 5.0
  seed: 0
