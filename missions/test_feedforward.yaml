# Feed-forward test (about 43 s): both formations join for 15 s, then fly a
# 3 m/s leg of 24 s side by side and hover. Command feed-forward is on (the
# default), so every agent tracks its moving slot instead of trailing it, and the
# track legs ramp their speed over leader_blend (default 2 s) at both ends: a mean
# of 3 m/s over the 24 s, a peak of 72 m / 22 s = 3.27 m/s.
# The formations stay 60 m apart in y, so their footprints never overlap.
# Format: docs/mission-format.md. Units: m, s, rad, kg; world frame ENU, z up.
mission:
  name: test_feedforward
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
        - {phase: track, to: [72, 60, 10], speed: 3.0}  # 15.0 - 39.0 s
        - {phase: hover, duration: 4}                   # 39.0 - 43.0 s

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
        - {phase: track, to: [72, 0, 10], speed: 3.0}   # 15.0 - 39.0 s
        - {phase: hover, duration: 4}                   # 39.0 - 43.0 s
