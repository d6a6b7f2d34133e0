# Short mission for integration tests, both formations (about 40 s): join 15 s,
# one track of about 10 s, hover 15 s. The formations stay 60 m apart in y, so
# their footprints never overlap.
# Format: docs/mission-format.md. Units: m, s, rad, kg; world frame ENU, z up.
mission:
  name: test_short
  min_separation: 5.0
  min_altitude_separation: 8.0
  footprint_margin: 5.0

formations:
  - id: 1
    scheme: servo
    mass: 2.0
    agents:
      - {id: 1, offset: [-10, 0, 0], initial_position: [-14, 63, 0]}
      - {id: 2, offset: [20, -20, 0], initial_position: [16, 45, 0]}
      - {id: 3, offset: [20, 20, 0], initial_position: [25, 77, 0]}
    relay_graph: {1: [2, 3], 2: [1, 3], 3: [1, 2]}
    plan:
      start: [0, 60, 10]
      yaw: 0.0
      legs:
        - {phase: join, duration: 15}                   #  0.0 - 15.0 s
        - {phase: track, to: [30, 60, 12], speed: 3.0}  # 15.0 - 25.0 s
        - {phase: hover, duration: 15}                  # 25.0 - 40.0 s

  - id: 2
    scheme: model_following
    mass: 3.0
    agents:
      - {id: 4, offset: [-50, 20, 0], initial_position: [-44, 26, 0]}
      - {id: 5, offset: [30, 20, 0], initial_position: [36, 14, 0]}
      - {id: 6, offset: [-30, -20, 0], initial_position: [-34, -26, 0]}
      - {id: 7, offset: [50, -20, 0], initial_position: [45, -14, 0]}
    relay_graph: {4: [6, 5], 5: [7, 4], 6: [4, 7], 7: [5, 6]}
    plan:
      start: [0, 0, 10]
      yaw: 0.0
      legs:
        - {phase: join, duration: 15}                   #  0.0 - 15.0 s
        - {phase: track, to: [20, 0, 12], speed: 2.0}   # 15.0 - 25.0 s
        - {phase: hover, duration: 15}                  # 25.0 - 40.1 s
