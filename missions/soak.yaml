# Soak (issue 18): the paper's scenario (missions/paper_scenario.yaml) flown in a loop
# for more than two hours of mission time, to see memory, file descriptors and the bag
# over hours (test/integration/test_soak.py, QF_SOAK=1).
#   Each formation joins once, then flies the paper's legs and hover, and legs back
#   to its join point, `repeat` times (docs/mission-format.md#formationsiplan).
#   Formation 1 returns north of formation 2 (y = 60, footprints apart) at 30 m and
#   descends there; formation 2 returns low along y = 0 at 1.6 m/s, so that both
#   loops last 196.4 s and every repetition has the paper's relative timing (the
#   loops drift apart by 0.018 s a repetition; the plan checks sample all of them).
# The paper's law: feedforward: false, as in paper_scenario.yaml.
# 25 s of join + 37 x 196.4 s = 7290 s (> 2 h); the soak flies 7200 s of it.
# Format: docs/mission-format.md. Units: m, s, rad, kg; world frame ENU, z up.
mission:
  name: soak
  min_separation: 5.0             # [m] between any two slots, any formations
  min_altitude_separation: 8.0    # [m] between formations whose footprints overlap
  footprint_margin: 5.0           # [m] around each formation's slot hull
  max_speed: 4.0                  # [m/s] peak VL speed of any leg
  min_sweep_period: 15.0          # [s] within the closed-loop bandwidth
  sample_dt: 0.5                  # [s] plan-check grid

formations:
  - id: 1
    scheme: servo
    feedforward: false              # the paper's law
    mass: 2.0
    agents:
      - {id: 1, offset: [-10, 0, 0], initial_position: [-14, 63, 0]}
      - {id: 2, offset: [20, -20, 0], initial_position: [16, 45, 0]}
      - {id: 3, offset: [20, 20, 0], initial_position: [25, 77, 0]}
    relay_graph: {1: [2, 3], 2: [1, 3], 3: [1, 2]}
    plan:
      start: [0, 60, 10]
      yaw: 0.0
      repeat: 37                    # legs[1] to legs[7], 196.4 s each
      legs:
        - {phase: join, duration: 25}                   #   0.0 -  25.0 s
        - {phase: track, to: [30, 60, 30], speed: 2.5}  #  25.0 -  39.4 s, climb 20 m
        - {phase: track, to: [90, 0, 30], speed: 3.0}   #  39.4 -  67.7 s, over formation 2
        - {phase: track, to: [130, 0, 24], speed: 2.0}  #  67.7 -  87.9 s, descend 6 m
        - {phase: hover, duration: 60}                  #  87.9 - 147.9 s
        - {phase: track, to: [130, 60, 30], speed: 3.0} # 147.9 - 168.0 s, back north, up
        - {phase: track, to: [0, 60, 30], speed: 3.0}   # 168.0 - 211.4 s, west at 30 m
        - {phase: track, to: [0, 60, 10], speed: 2.0}   # 211.4 - 221.4 s, down to the start

  - id: 2
    scheme: model_following
    feedforward: false              # the paper's law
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
      repeat: 37                    # legs[1] to legs[5], 196.4 s each
      legs:
        - {phase: join, duration: 30}                   #   0.0 -  30.0 s
        - {phase: track, to: [40, 0, 13], speed: 2.0}   #  30.0 -  50.1 s, climb 3 m
        - {phase: sweep, to: [100, 0, 13], speed: 2.0, amplitude: 8.0, period: 20.0}
                                                        #  50.1 -  80.1 s, 1.5 periods
        - {phase: track, to: [130, 0, 10], speed: 2.0}  #  80.1 -  95.1 s, descend 3 m
        - {phase: hover, duration: 50}                  #  95.1 - 145.1 s
        - {phase: track, to: [0, 0, 10], speed: 1.6}    # 145.1 - 226.4 s, back west, low

faults: []
