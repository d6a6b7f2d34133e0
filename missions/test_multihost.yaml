# The short two-formation mission of the multi-host graph tests (run_multihost.py):
# join, a short track, hover; 28 s. The faults come from the tests' options
# (--link-down, --clock-offset), so the same file flies on one host too.
# Format: docs/mission-format.md. Units: m, s, rad, kg; world frame ENU, z up.
mission:
  name: test_multihost
  min_separation: 5.0
  min_altitude_separation: 8.0
  footprint_margin: 5.0

formations:
  - id: 1
    scheme: servo
    mass: 2.0
    agents:
      - {id: 1, offset: [-10, 0, 0], initial_position: [-13, 4, 0]}
      - {id: 2, offset: [20, -20, 0], initial_position: [16, -15, 0]}
      - {id: 3, offset: [20, 20, 0], initial_position: [24, 16, 0]}
    relay_graph: {1: [2, 3], 2: [1, 3], 3: [1, 2]}
    plan:
      start: [0, 0, 16]
      yaw: 0.0
      legs:
        - {phase: join, duration: 10}                   #  0.0 - 10.0 s
        - {phase: track, to: [12, 0, 18], speed: 2.0}   # 10.0 - 16.1 s
        - {phase: hover, duration: 12}                  # to 28 s

  - id: 2
    scheme: model_following
    mass: 3.0
    agents:
      - {id: 4, offset: [-50, 20, 0], initial_position: [-46, 25, 0]}
      - {id: 5, offset: [30, 20, 0], initial_position: [34, 25, 0]}
      - {id: 6, offset: [-30, -20, 0], initial_position: [-34, -25, 0]}
      - {id: 7, offset: [50, -20, 0], initial_position: [46, -25, 0]}
    relay_graph: {4: [6, 5], 5: [7, 4], 6: [4, 7], 7: [5, 6]}
    plan:
      start: [0, 0, 6]
      yaw: 0.0
      legs:
        - {phase: join, duration: 10}                   #  0.0 - 10.0 s
        - {phase: track, to: [12, 0, 6], speed: 2.0}    # 10.0 - 16.0 s
        - {phase: hover, duration: 12}                  # to 28 s
