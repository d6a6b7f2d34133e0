# Heartbeat of a ground station, for its peer station and for operators.

# stamp: station clock; frame_id: world
std_msgs/Header header
# node name of the station, e.g. formation1/ground_station
string station
# formation the station owns
uint32 formation
# formations it commands now (its own, plus the peer's while covering it)
uint32[] covering
# mission time of each covered formation, in the order of covering [s]
float64[] covering_mission_time
# commanded virtual-leader altitude of each covered formation [m; world z]
float64[] covering_altitude
# commanded virtual-leader position of each covered formation [m; world frame], so
# that a station taking over a formation flown by goals (plan: interactive) holds it
# where it is
geometry_msgs/Point[] covering_position
# phase of its own formation's mission
string phase
# mission time of its own formation [s]
float64 mission_time
# virtual-leader altitude it commands now for its own formation [m; world z]
float64 commanded_altitude
# true while it holds its formation's altitude to keep the height separation
bool altitude_hold
# one line on what it is doing (takeover, hand-back, hold, ...)
string note
# agents of the own formation lost: heard from before, but no status for
# agent_lost_timeout (the agent is dead or its link is down)
uint32[] agents_lost
# shape in force of its own formation (VirtualLeaderCommand.shape)
string shape
# members of its own formation, in agent order (VirtualLeaderCommand.members)
uint32[] members
# their offsets now [m; world frame], one per member (mid-way while a reshape
# runs), so that a standby station taking over holds the slots where they are
geometry_msgs/Point[] offsets
# heartbeats refused since start: unsigned, wrongly signed, replayed or out of
# the signature window (docs/security.md)
uint32 refused_heartbeats
# session of the station: random per start (see VirtualLeaderCommand.session)
uint64 session
# heartbeat sequence number within the session, from 1
uint64 seq
# Ed25519 signature by the station's private key (its peer holds the public key)
# over the canonical encoding of every other field (qf_core.signing); all
# zero: unsigned
uint8[64] signature
