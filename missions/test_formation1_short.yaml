# Short mission for integration tests, formation 1 only (about 30 s): join 15 s,
# one track of about 10 s, hover 5 s.
# Format: docs/mission-format.md. Units: m, s, rad, kg; world frame ENU, z up.
mission:
  name: test_formation1_short
  min_separation: 5.0
  min_altitude_separation: 8.0
  footprint_margin: 5.0

formations:
  - id: 1
    scheme: servo
    mass: 2.0
    agents:
      - {id: 1, offset: [-10, 0, 0], initial_position: [-14, 3, 0]}
      - {id: 2, offset: [20, -20, 0], initial_position: [16, -15, 0]}
      - {id: 3, offset: [20, 20, 0], initial_position: [25, 17, 0]}
    relay_graph: {1: [2, 3], 2: [1, 3], 3: [1, 2]}
    plan:
      start: [0, 0, 10]
      yaw: 0.0
      legs:
        - {phase: join, duration: 15}                   #  0.0 - 15.0 s
        - {phase: track, to: [30, 0, 12], speed: 3.0}   # 15.0 - 25.0 s
        - {phase: hover, duration: 5}                   # 25.0 - 30.0 s
