# Fig. 6 of the paper: the displacements of Fig. 3 with starts and goals chosen
# (x_i(0) - x_i(t_f) = z_i), disk robots of radius 0.25 and one disk obstacle. The paper's
# in-order schedule (step 1, then step 2) drives robot r1 through the obstacle, but a monotone
# collision-free path through the coordination box [0, T1] x [0, T2] exists (checked on a
# 300 x 300 grid with a Lipschitz margin: e.g. all of step 2 first, then step 1), so an
# optimal collision-free plan exists.
name: fig6
robots:
  - {name: r1, start: [2.0, 0.5], goal: [0.0, 0.0], radius: 0.25}
  - {name: r2, start: [2.2, 2.4], goal: [1.2, 1.6], radius: 0.25}
  - {name: r3, start: [2.7, 0.6], goal: [2.4, -0.4], radius: 0.25}
  - {name: r4, start: [3.1, 2.6], goal: [3.6, 0.6], radius: 0.25}
  - {name: r5, start: [0.8, -2.2], goal: [1.0, -1.6], radius: 0.25}
obstacles:
  - {center: [1.625, -0.125], radius: 0.28}
planner:
  time_limit: 5.0
  seed: 0
