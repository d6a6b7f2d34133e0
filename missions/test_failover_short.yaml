# The two-formation test mission with faults, for the failover graph tests:
#   t = 16-24 s  uplink of quad 2 cut: a neighbour relays, then back to direct.
#   t = 20 s on  uplink of quad 6 and both its relay links cut: it holds, then lands.
#   t = 28 s     ground station 1 killed (kill -9): station 2 takes formation 1 over.
#   t = 34 s     ground station 1 restarted: it takes formation 1 back.
# Format: docs/mission-format.md. Units: m, s, rad, kg; world frame ENU, z up.
mission:
  name: test_failover_short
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
        - {phase: join, duration: 15}                   #  0.0 - 15.0 s
        - {phase: track, to: [20, 0, 18], speed: 2.0}   # 15.0 - 25.0 s
        - {phase: hover, duration: 25}                  # 25.0 - 50.0 s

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
        - {phase: join, duration: 15}                   #  0.0 - 15.0 s
        - {phase: track, to: [20, 0, 6], speed: 2.0}    # 15.0 - 25.0 s
        - {phase: hover, duration: 25}                  # 25.0 - 50.0 s

faults:
  - {at: 16, kind: cut_uplink, agent: 2, duration: 8}
  - {at: 20, kind: cut_uplink, agent: 6}
  - {at: 20, kind: cut_relay, from: 4, to: 6}
  - {at: 20, kind: cut_relay, from: 7, to: 6}
  - {at: 28, kind: stop_station, formation: 1}
  - {at: 34, kind: restart_station, formation: 1}
