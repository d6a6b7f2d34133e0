# Short mission for graph tests, formation 1 only (30 s): join 15 s, then a
# reshape leg that flies the triangle into an equilateral one of side 20 m in
# 8 s while quad 2's uplink is cut (it reshapes on a neighbour's relay), hover 7 s.
# Format: docs/mission-format.md. Units: m, s, rad, kg; world frame ENU, z up.
mission:
  name: test_reshape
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
        - {phase: join, duration: 15}                                #  0.0 - 15.0 s
        - {phase: reshape, shape: triangle, spacing: 20, duration: 8}  # 15.0 - 23.0 s
        - {phase: hover, duration: 7}                                # 23.0 - 30.0 s

faults:
  - {at: 13.0, kind: cut_uplink, agent: 2, duration: 14.0}
