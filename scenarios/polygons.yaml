# Four robots near an L-shaped polygon (vertices listed clockwise) and a triangle.
# r4 starts in the pocket under the L and must get out of it; the paper's in-order
# schedule clips the L, a reordered schedule of the same optimal steps does not.
name: polygons
robots:
  - {name: r1, start: [0.0, 0.0], goal: [1.6, 1.5], radius: 0.2}
  - {name: r2, start: [1.0, 0.0], goal: [3.0, 0.5], radius: 0.2}
  - {name: r3, start: [0.0, 3.0], goal: [1.0, 4.0], radius: 0.2}
  - {name: r4, start: [3.2, 2.3], goal: [5.2, 1.9], radius: 0.2}
obstacles:
  - {polygon: [[2.0, 2.0], [2.0, 3.0], [4.0, 3.0], [4.0, 2.6], [2.4, 2.6], [2.4, 2.0]]}
  - {polygon: [[-1.0, 1.5], [0.0, 1.2], [-0.6, 2.2]]}
planner:
  time_limit: 5.0
  seed: 0
