# The paper's two formations, flown by an operator's goals (plan: interactive).
#   Formation 1 (triangle, quads 1-3, LQR PI servomechanism, 2 kg) and formation 2
#   (parallelogram, quads 4-7, LQR PI model following, 3 kg) stand on the ground where
#   the paper scenario starts them, and wait there for goals on their stations'
#   actions: /formation{F}/ground_station/takeoff, go_to, follow_path, land
#   (docs/tutorial.md, examples/first_flight.py). Each goal is checked against the
#   limits below before it flies: peak speed, the geofence, the separation between
#   slots, and the height separation between the formations wherever their
#   footprints overlap.
# Format: docs/mission-format.md. Units: m, s, rad, kg; world frame ENU, z up.
mission:
  name: interactive
  min_separation: 5.0             # [m] between any two slots, any formations
  min_altitude_separation: 8.0    # [m] between formations whose footprints overlap
  footprint_margin: 5.0           # [m] around each formation's slot hull
  max_speed: 4.0                  # [m/s] peak VL speed of any goal's leg

geofence:
  box: {x: [-150, 150], y: [-150, 150]}
  ceiling: 60.0

formations:
  - id: 1
    scheme: servo
    mass: 2.0
    agents:
      - {id: 1, offset: [-10, 0, 0], initial_position: [-14, 63, 0]}
      - {id: 2, offset: [20, -20, 0], initial_position: [16, 45, 0]}
      - {id: 3, offset: [20, 20, 0], initial_position: [25, 77, 0]}
    relay_graph: {1: [2, 3], 2: [1, 3], 3: [1, 2]}
    plan: interactive

  - id: 2
    scheme: model_following
    mass: 3.0
    agents:
      - {id: 4, offset: [-50, 20, 0], initial_position: [-44, 26, 0]}
      - {id: 5, offset: [30, 20, 0], initial_position: [36, 14, 0]}
      - {id: 6, offset: [-30, -20, 0], initial_position: [-34, -26, 0]}
      - {id: 7, offset: [50, -20, 0], initial_position: [45, -14, 0]}
    relay_graph: {4: [6, 5], 5: [7, 4], 6: [4, 7], 7: [5, 6]}
    plan: interactive

faults: []
