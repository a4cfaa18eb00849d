# The hardware model of Sec. V: the robots of Fig. 6 with different top speeds (MagMites
# differ) and a field that turns at most 0.5 rad/s, starting along the x axis. The optimum
# with instant jumps is perim(conv{+-z_i / b_i}) / 4; the rotations add time on top
# (stop-and-turn), and moving while the field turns wins most of it back.
name: hardware
robots:
  - {name: r1, start: [2.0, 0.5], goal: [0.0, 0.0], radius: 0.25, max_speed: 1.0}
  - {name: r2, start: [2.2, 2.4], goal: [1.2, 1.6], radius: 0.25, max_speed: 0.5}
  - {name: r3, start: [2.7, 0.6], goal: [2.4, -0.4], radius: 0.25, max_speed: 0.8}
  - {name: r4, start: [3.1, 2.6], goal: [3.6, 0.6], radius: 0.25, max_speed: 1.2}
  - {name: r5, start: [0.8, -2.2], goal: [1.0, -1.6], radius: 0.25, max_speed: 0.3}
obstacles:
  - {center: [1.625, -0.125], radius: 0.28}
field:
  max_turn_rate: 0.5
  initial_heading: 0.0
planner:
  time_limit: 5.0
  seed: 0
