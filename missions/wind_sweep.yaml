# Both schemes under the same disturbance (about 61 s): a steady wind of 3.2 m/s
# with light Dryden gusts (MIL-F-8785C, W20 = 7.7 m/s) and noisy odometry. The
# formations join, sweep side by side (period 16 s, amplitude 4 m) and hover, so
# the analysis can compare error and effort, check that the integral action
# removes the wind's offset in the hover, and set the flown sweep beside the
# closed-loop response predicted from the design model. Feed-forward is on.
# The formations stay 60 m apart in y, so their footprints never overlap.
# Format: docs/mission-format.md. Units: m, s, rad, kg; world frame ENU, z up.
mission:
  name: wind_sweep
  min_separation: 5.0
  min_altitude_separation: 8.0
  footprint_margin: 5.0

disturbance:
  wind: [3.0, 1.0, 0.0]
  gust_intensity: 7.7
  odometry_noise: {position: 0.02, velocity: 0.05}
  seed: 7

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
        - {phase: sweep, to: [64, 60, 10], speed: 2.0, amplitude: 4.0, period: 16.0}
        - {phase: hover, duration: 14}                  # 47.0 - 61.0 s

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
        - {phase: sweep, to: [64, 0, 10], speed: 2.0, amplitude: 4.0, period: 16.0}
        - {phase: hover, duration: 14}                  # 47.0 - 61.0 s
