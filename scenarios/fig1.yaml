# Fig. 1 of the paper: three robots with bounded speed that must all move in the same
# direction. The paper gives no coordinates; these starts and goals reproduce its shape:
# all three displacements are vertices of conv{+-z_i}, so the optimal plan has eta = 3 steps.
name: fig1
robots:
  - {name: r1, start: [0.0, 0.0], goal: [2.0, 1.5], radius: 0.2}
  - {name: r2, start: [2.5, -0.5], goal: [3.0, 2.0], radius: 0.2}
  - {name: r3, start: [4.0, 1.5], goal: [2.0, 3.5], radius: 0.2}
planner:
  time_limit: 5.0
  seed: 0
