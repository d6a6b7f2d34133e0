# Paper scenario (Section 4): both formations fly concurrently from t = 0.
#   Formation 1 (triangle, quads 1-3, LQR PI servomechanism, 2 kg) photographs
#   from above: join, three tracks with varying height, hover.
#   Formation 2 (parallelogram, quads 4-7, LQR PI model following, 3 kg) sprays
#   low: join (Fig. 10), tracks (Fig. 11), a sinusoidal sweep (Fig. 12), hover (Fig. 13).
# Formation 1 joins 60 m north of formation 2 (footprints apart), climbs to
# 30 m, then passes over formation 2 (at most 13 m): the vertical gap is at
# least 11 m wherever the footprints overlap (min_altitude_separation 8 m).
# The paper's law exactly: both formations fly with feedforward: false (the
# default, true, is the command feed-forward beyond the paper).
# Format: docs/mission-format.md. Units: m, s, rad, kg; world frame ENU, z up.
mission:
  name: paper_scenario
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
      legs:
        - {phase: join, duration: 25}                   #   0.0 -  25.0 s
        - {phase: track, to: [30, 60, 30], speed: 2.5}  #  25.0 -  39.4 s, climb 20 m
        - {phase: track, to: [90, 0, 30], speed: 3.0}   #  39.4 -  67.7 s, over formation 2
        - {phase: track, to: [130, 0, 24], speed: 2.0}  #  67.7 -  87.9 s, descend 6 m
        - {phase: hover, duration: 60}                  #  87.9 - 147.9 s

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
      legs:
        - {phase: join, duration: 30}                   #   0.0 -  30.0 s
        - {phase: track, to: [40, 0, 13], speed: 2.0}   #  30.0 -  50.1 s, climb 3 m
        - {phase: sweep, to: [100, 0, 13], speed: 2.0, amplitude: 8.0, period: 20.0}
                                                        #  50.1 -  80.1 s, 1.5 periods
        - {phase: track, to: [130, 0, 10], speed: 2.0}  #  80.1 -  95.1 s, descend 3 m
        - {phase: hover, duration: 50}                  #  95.1 - 145.1 s

faults: []
