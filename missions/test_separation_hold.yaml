# Run-time separation, for the separation-hold graph test (about 40 s), formation 1
# only. quad2 loses its uplink and both relays at t = 12 s, when the virtual leader
# starts its track leg: it holds its slot of that moment, then lands. quad1's slot
# moves on towards the place where quad2 holds and ends 3 m from it: quad1's
# separation guard must hold it short of quad2 until quad2 has descended.
#   t =  0 - 12 s   join at (0, 0, 10)
#   t = 12 - 18 s   track to (9, 0, 10): quad1's slot goes from x = -12 to x = -3 m
#   t = 18 - 40 s   hover
# Format: docs/mission-format.md. Units: m, s, rad, kg; world frame ENU, z up.
mission:
  name: test_separation_hold
  min_separation: 5.0
  min_altitude_separation: 8.0
  footprint_margin: 5.0

formations:
  - id: 1
    scheme: servo
    mass: 2.0
    agents:
      - {id: 1, offset: [-12, 0, 0], initial_position: [-13, 2, 0]}
      - {id: 2, offset: [0, 0, 0], initial_position: [1, -2, 0]}
      - {id: 3, offset: [0, 12, 0], initial_position: [2, 13, 0]}
    relay_graph: {1: [2, 3], 2: [1, 3], 3: [1, 2]}
    plan:
      start: [0, 0, 10]
      yaw: 0.0
      legs:
        - {phase: join, duration: 12}                   #  0.0 - 12.0 s
        - {phase: track, to: [9, 0, 10], speed: 1.5}    # 12.0 - 18.0 s
        - {phase: hover, duration: 22}                  # 18.0 - 40.0 s

faults:
  - {at: 12, kind: cut_uplink, agent: 2}
  - {at: 12, kind: cut_relay, from: 1, to: 2}
  - {at: 12, kind: cut_relay, from: 3, to: 2}
