# Fig. 4 of the paper: fifty robots, goals at the origin, point robots. The positions
# were generated once (numpy default_rng(4): six hull points at angles 0.1 + k pi/6 and radii 2.85..3.1,
# 44 points uniform in the disk of radius 2.3) and written here. conv{+-z_i} has 12 vertices,
# so the optimal plan has eta = 6 steps.
name: fig4
robots:
  - {name: r1, start: [0.1016, 0.6494], goal: [0.0, 0.0], radius: 0.0}
  - {name: r2, start: [1.8547, -0.483], goal: [0.0, 0.0], radius: 0.0}
  - {name: r3, start: [1.3235, 0.5602], goal: [0.0, 0.0], radius: 0.0}
  - {name: r4, start: [2.1732, -0.3245], goal: [0.0, 0.0], radius: 0.0}
  - {name: r5, start: [0.8919, -0.816], goal: [0.0, 0.0], radius: 0.0}
  - {name: r6, start: [-1.4224, -0.1844], goal: [0.0, 0.0], radius: 0.0}
  - {name: r7, start: [0.9424, 2.0369], goal: [0.0, 0.0], radius: 0.0}
  - {name: r8, start: [-0.2895, 2.8855], goal: [0.0, 0.0], radius: 0.0}
  - {name: r9, start: [-0.6903, -1.2707], goal: [0.0, 0.0], radius: 0.0}
  - {name: r10, start: [0.314, 0.5387], goal: [0.0, 0.0], radius: 0.0}
  - {name: r11, start: [-0.0874, -1.7832], goal: [0.0, 0.0], radius: 0.0}
  - {name: r12, start: [2.985, 0.2995], goal: [0.0, 0.0], radius: 0.0}
  - {name: r13, start: [0.4938, -0.5682], goal: [0.0, 0.0], radius: 0.0}
  - {name: r14, start: [-1.8944, 0.6661], goal: [0.0, 0.0], radius: 0.0}
  - {name: r15, start: [0.001, 2.1095], goal: [0.0, 0.0], radius: 0.0}
  - {name: r16, start: [-0.0381, 0.8087], goal: [0.0, 0.0], radius: 0.0}
  - {name: r17, start: [2.0381, 0.0521], goal: [0.0, 0.0], radius: 0.0}
  - {name: r18, start: [-0.6357, -1.5146], goal: [0.0, 0.0], radius: 0.0}
  - {name: r19, start: [1.9093, 0.171], goal: [0.0, 0.0], radius: 0.0}
  - {name: r20, start: [-1.226, -1.9379], goal: [0.0, 0.0], radius: 0.0}
  - {name: r21, start: [1.7674, -0.5415], goal: [0.0, 0.0], radius: 0.0}
  - {name: r22, start: [-0.0098, -0.0293], goal: [0.0, 0.0], radius: 0.0}
  - {name: r23, start: [0.7709, -0.0582], goal: [0.0, 0.0], radius: 0.0}
  - {name: r24, start: [0.0015, 0.4483], goal: [0.0, 0.0], radius: 0.0}
  - {name: r25, start: [1.4732, -1.0307], goal: [0.0, 0.0], radius: 0.0}
  - {name: r26, start: [1.8502, -0.1051], goal: [0.0, 0.0], radius: 0.0}
  - {name: r27, start: [1.2742, 2.826], goal: [0.0, 0.0], radius: 0.0}
  - {name: r28, start: [0.1229, 0.9414], goal: [0.0, 0.0], radius: 0.0}
  - {name: r29, start: [-1.8056, -0.4959], goal: [0.0, 0.0], radius: 0.0}
  - {name: r30, start: [-1.2075, 0.0271], goal: [0.0, 0.0], radius: 0.0}
  - {name: r31, start: [0.8857, 1.2449], goal: [0.0, 0.0], radius: 0.0}
  - {name: r32, start: [2.0199, 0.3773], goal: [0.0, 0.0], radius: 0.0}
  - {name: r33, start: [-0.5965, -0.0032], goal: [0.0, 0.0], radius: 0.0}
  - {name: r34, start: [-2.6893, 1.2126], goal: [0.0, 0.0], radius: 0.0}
  - {name: r35, start: [1.7095, 0.2021], goal: [0.0, 0.0], radius: 0.0}
  - {name: r36, start: [-1.068, 1.977], goal: [0.0, 0.0], radius: 0.0}
  - {name: r37, start: [-0.5698, -0.699], goal: [0.0, 0.0], radius: 0.0}
  - {name: r38, start: [-0.8862, 1.4124], goal: [0.0, 0.0], radius: 0.0}
  - {name: r39, start: [-1.7811, 2.4759], goal: [0.0, 0.0], radius: 0.0}
  - {name: r40, start: [2.0004, 0.4088], goal: [0.0, 0.0], radius: 0.0}
  - {name: r41, start: [-0.7568, 0.6168], goal: [0.0, 0.0], radius: 0.0}
  - {name: r42, start: [-1.4826, 0.5007], goal: [0.0, 0.0], radius: 0.0}
  - {name: r43, start: [-0.0014, 2.0975], goal: [0.0, 0.0], radius: 0.0}
  - {name: r44, start: [2.3136, 1.6643], goal: [0.0, 0.0], radius: 0.0}
  - {name: r45, start: [-0.1102, -1.3019], goal: [0.0, 0.0], radius: 0.0}
  - {name: r46, start: [-0.3197, 1.3292], goal: [0.0, 0.0], radius: 0.0}
  - {name: r47, start: [0.762, -1.6864], goal: [0.0, 0.0], radius: 0.0}
  - {name: r48, start: [1.3887, -1.4972], goal: [0.0, 0.0], radius: 0.0}
  - {name: r49, start: [-1.9692, -0.5368], goal: [0.0, 0.0], radius: 0.0}
  - {name: r50, start: [-1.9715, 0.9204], goal: [0.0, 0.0], radius: 0.0}
planner:
  time_limit: 5.0
  seed: 0
