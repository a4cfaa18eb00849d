# Six robots in two rows shift across a walled 6 x 4 arena; the goals of the top row touch
# nothing but come within 0.2 of the walls.
name: walled
robots:
  - {name: r1, start: [0.5, 0.5], goal: [2.9, 1.4], radius: 0.3}
  - {name: r2, start: [1.7, 0.5], goal: [4.1, 1.6], radius: 0.3}
  - {name: r3, start: [2.9, 0.5], goal: [5.3, 1.5], radius: 0.3}
  - {name: r4, start: [0.5, 2.0], goal: [2.6, 3.2], radius: 0.3}
  - {name: r5, start: [1.7, 2.0], goal: [3.9, 3.5], radius: 0.3}
  - {name: r6, start: [2.9, 2.0], goal: [5.1, 3.4], radius: 0.3}
workspace: [0.0, 0.0, 6.0, 4.0]
planner:
  time_limit: 5.0
  seed: 0
