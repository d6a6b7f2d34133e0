# Same trajectory (paper, Fig. 14): both formations fly the same horizontal
# path at the same time, formation 1 always 10 m above formation 2, so their
# Y positions can be compared scheme against scheme. The footprints overlap
# all the time; the vertical gap (10 m) exceeds min_altitude_separation (8 m).
# Formation 1's quads start on the ground about 20 m below their slots.
# Format: docs/mission-format.md. Units: m, s, rad, kg; world frame ENU, z up.
mission:
  name: same_trajectory
  min_separation: 5.0
  min_altitude_separation: 8.0
  footprint_margin: 5.0

formations:
  - id: 1
    scheme: servo
    mass: 2.0
    agents:
      - {id: 1, offset: [-10, 0, 0], initial_position: [-12, 3, 0]}
      - {id: 2, offset: [20, -20, 0], initial_position: [17, -16, 0]}
      - {id: 3, offset: [20, 20, 0], initial_position: [16, 24, 0]}
    relay_graph: {1: [2, 3], 2: [1, 3], 3: [1, 2]}
    plan:
      start: [0, 0, 20]
      yaw: 0.0
      legs:
        - {phase: join, duration: 30}
        - {phase: track, to: [40, 30, 22], speed: 2.5}
        - {phase: track, to: [80, -10, 24], speed: 2.5}
        - {phase: track, to: [120, 20, 24], speed: 2.5}
        - {phase: hover, duration: 20}

  - id: 2
    scheme: model_following
    mass: 3.0
    agents:
      - {id: 4, offset: [-50, 20, 0], initial_position: [-45, 25, 0]}
      - {id: 5, offset: [30, 20, 0], initial_position: [35, 15, 0]}
      - {id: 6, offset: [-30, -20, 0], initial_position: [-34, -25, 0]}
      - {id: 7, offset: [50, -20, 0], initial_position: [46, -15, 0]}
    relay_graph: {4: [6, 5], 5: [7, 4], 6: [4, 7], 7: [5, 6]}
    plan:
      start: [0, 0, 10]
      yaw: 0.0
      legs:
        - {phase: join, duration: 30}
        - {phase: track, to: [40, 30, 12], speed: 2.5}
        - {phase: track, to: [80, -10, 14], speed: 2.5}
        - {phase: track, to: [120, 20, 14], speed: 2.5}
        - {phase: hover, duration: 20}
