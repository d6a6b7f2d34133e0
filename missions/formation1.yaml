# Formation 1 alone (triangle, quads 1-3, LQR PI servomechanism, 2 kg):
# join, three straight tracks with height changes, hover. About 89 s.
# Format: docs/mission-format.md. Units: m, s, rad, kg; world frame ENU, z up.
mission:
  name: formation1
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
        - {phase: join, duration: 25}                   #  0.0 - 25.0 s
        - {phase: track, to: [40, 0, 20], speed: 3.0}   # 25.0 - 38.7 s, climb 10 m
        - {phase: track, to: [40, 40, 15], speed: 3.0}  # 38.7 - 52.2 s, descend 5 m
        - {phase: track, to: [0, 40, 25], speed: 2.5}   # 52.2 - 68.7 s, climb 10 m
        - {phase: hover, duration: 20}                  # 68.7 - 88.7 s
