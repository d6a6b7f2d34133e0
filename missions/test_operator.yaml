# Graph test of the operator's commands (hold, one quadcopter's land, land_all):
# both formations low (4 m) and 60 m apart in y, so their footprints never overlap
# and a landing takes some 8 s; each quadcopter starts below its slot. join 10 s,
# then a long hover the operator interrupts (the test stops the run).
# Format: docs/mission-format.md. Units: m, s, rad, kg; world frame ENU, z up.
mission:
  name: test_operator
  min_separation: 5.0
  min_altitude_separation: 8.0
  footprint_margin: 5.0

formations:
  - id: 1
    scheme: servo
    mass: 2.0
    agents:
      - {id: 1, offset: [-10, 0, 0], initial_position: [-10, 60, 0]}
      - {id: 2, offset: [20, -20, 0], initial_position: [20, 40, 0]}
      - {id: 3, offset: [20, 20, 0], initial_position: [20, 80, 0]}
    relay_graph: {1: [2, 3], 2: [1, 3], 3: [1, 2]}
    plan:
      start: [0, 60, 4]
      yaw: 0.0
      legs:
        - {phase: join, duration: 10}                   #  0 - 10 s
        - {phase: hover, duration: 290}                 # 10 - 300 s

  - id: 2
    scheme: model_following
    mass: 3.0
    agents:
      - {id: 4, offset: [-50, 20, 0], initial_position: [-50, 20, 0]}
      - {id: 5, offset: [30, 20, 0], initial_position: [30, 20, 0]}
      - {id: 6, offset: [-30, -20, 0], initial_position: [-30, -20, 0]}
      - {id: 7, offset: [50, -20, 0], initial_position: [50, -20, 0]}
    relay_graph: {4: [6, 5], 5: [7, 4], 6: [4, 7], 7: [5, 6]}
    plan:
      start: [0, 0, 4]
      yaw: 0.0
      legs:
        - {phase: join, duration: 10}                   #  0 - 10 s
        - {phase: track, to: [30, 0, 4], speed: 1.0}    # 10 - 40 s: a moving leader to hold
        - {phase: hover, duration: 260}                 # 40 - 300 s
