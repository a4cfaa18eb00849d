name: tunnel
description: >-
  Two robots in a one-cell corridor with a side pocket (a grid map of the
  multi-agent path-finding benchmark). No optimal plan exists; moving one
  robot at a time does: r2 waits in the pocket while r1 goes by.
map: maps/tunnel.map            # row 0 at the top; one unit per cell
robots:
  - {name: r1, start: [0.5, 0.5], goal: [3.5, 4.5], radius: 0.3}
  - {name: r2, start: [2.5, 4.5], goal: [0.5, 5.5], radius: 0.3}
planner:
  time_limit: 5.0
