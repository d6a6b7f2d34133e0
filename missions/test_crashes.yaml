# Crash matrix in one short run (about 30 s; test/integration/test_crashes.py):
# quad2's uplink is cut from 8 s, so it flies on its neighbours' relays; the
# recorder is killed at 11 s and restarted at 12 s (next split of the same bag);
# quad1's agent is killed at 16 s and restarted at 22 s (its plant holds; quad2
# switches to quad3's relays); quad3's plant is killed at 25 s for good (its
# agent reports no odometry and stops relaying).
# Format: docs/mission-format.md. Units: m, s, rad, kg; world frame ENU, z up.
mission:
  name: test_crashes
  min_separation: 5.0
  min_altitude_separation: 8.0
  footprint_margin: 5.0

formations:
  - id: 1
    scheme: servo
    feedforward: false  # the crash matrix is checked on the paper law (see README)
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

faults:
  - {at: 8, kind: cut_uplink, agent: 2}
  - {at: 16, kind: kill, target: agent, agent: 1, restart_after: 6}
  - {at: 11, kind: kill, target: recorder, restart_after: 1}
  - {at: 25, kind: kill, target: plant, agent: 3}
