# One robot whose straight line to its goal crosses a disk obstacle. With one robot
# the optimal plan is that straight line (eta = 1), so no optimal plan is collision-free.
name: blocked
robots:
  - {name: r1, start: [0.0, 0.0], goal: [4.0, 0.0], radius: 0.2}
obstacles:
  - {center: [2.0, 0.1], radius: 0.5}
planner:
  time_limit: 5.0
  seed: 0
