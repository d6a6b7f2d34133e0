# What one agent is doing, published at the status rate.

# stamp: agent clock; frame_id: world
std_msgs/Header header
# quadcopter number (global numbering: 1-3 formation 1, 4-7 formation 2)
uint32 agent
# formation of the agent
uint32 formation
# control scheme: servo (LQR PI servomechanism) or model_following
string scheme
# where the tracked command comes from: ground_station, relay:quadN, none
string command_source
# flight mode: waiting (no command yet), tracking, holding (no source; hover
# at the last commanded point), landing, landed, overrun (control_rate below
# min_stable_rate: holding position, then landing)
string mode
# station named in the command in use (empty when none)
string station
# mission phase named in the command in use
string phase
# age of the command in use when this status was sent [s]
float64 command_age
# commanded slot: virtual leader plus formation offset [m; world frame]
geometry_msgs/Point commanded_position
# what the controller tracks now: y_r of the reference model (equal to the
# commanded slot for the servomechanism) [m; world frame]
geometry_msgs/Point reference
# measured position [m; world frame]; NaN while odometry is lost (odometry_lost)
geometry_msgs/Point position
# measured yaw [rad]
float64 yaw
# tracking error y_q - y_r [m; world frame]
geometry_msgs/Vector3 tracking_error
# formation error: position minus commanded slot [m; world frame]
geometry_msgs/Vector3 formation_error
# ||Upsilon||_2 of the latest control vector (mixed units: N and rad/s^2)
float64 control_effort
# number of the nearest other quadcopter heard from, 0 when none
uint32 nearest_neighbour
# distance to it [m]; NaN when no neighbour has been heard from
float64 nearest_neighbour_distance
# true when the tracked slot lay outside the mission's geofence and was clamped
# onto its boundary this period (parameters geofence_shape/bounds/ceiling)
bool geofence_clamped
# true while the run-time separation guard holds position: the nearest watched
# neighbour came within min_separation and is not yet min_separation +
# separation_hysteresis away
bool separation_hold
# input messages refused since start (uplink, relay, odom, watched statuses): NaN,
# inf, magnitudes beyond the bounds of qf_agent.input_checks, another formation, or
# a sender that is not a configured neighbour
uint32 refused_inputs
# commands refused since start (uplink and relays), per reason (docs/security.md):
# no signature
uint32 refused_unsigned
# a signature that does not verify with the formation key
uint32 refused_bad_signature
# a (session, seq) already seen, older than the newest of its session, or of a
# session the station has left
uint32 refused_replayed
# stamped outside signature_window of the agent's clock
uint32 refused_out_of_window
# time since the latest valid odometry arrived [s; agent clock]; NaN before the first
float64 odometry_age
# true while no odometry has arrived for odometry_timeout (the plant is dead or its
# link is down): no control is sent, no command is relayed, position is NaN
bool odometry_lost
# control rate achieved over the last rate_window seconds of control steps, on the
# agent clock [Hz]; NaN until the steps span half the window
float64 control_rate
# the lowest control rate the design is stable at: the sampled loop with one period of
# delay reaches spectral radius 1 at half this rate [Hz]
float64 min_stable_rate
# the control period the law is discretised for now: 1 / the control_rate parameter, or
# the achieved period once that drifts by more than 10 percent [s]
float64 law_period
