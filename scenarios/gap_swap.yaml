# Two robots swap sides through a gap between two disk obstacles that only one
# robot fits through (gap 0.9, robot diameter 0.6). Both steps are needed in between:
# r1 must pass early in step 2 and r2 late, so neither the in-order schedule nor the
# reverse one is collision-free, but a staircase through the coordination box is
# (checked on a 300 x 300 grid).
name: gap_swap
robots:
  - {name: r1, start: [-1.0, -0.1], goal: [3.0, 0.9], radius: 0.3}
  - {name: r2, start: [3.0, -0.8], goal: [-1.0, 0.2], radius: 0.3}
obstacles:
  - {center: [0.0, 1.45], radius: 1.0}
  - {center: [0.0, -1.45], radius: 1.0}
planner:
  time_limit: 5.0
  seed: 0
