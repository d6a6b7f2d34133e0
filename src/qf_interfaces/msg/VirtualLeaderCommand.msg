# A ground station's command to one quadcopter: where the formation's virtual
# leader is now. The agent adds its own formation offset to get its slot.

# stamp: when the station issued the command (station clock); frame_id: world
std_msgs/Header header
# formation the command is for (1: triangle, 2: parallelogram)
uint32 formation
# node name of the station that issued it, e.g. formation1/ground_station;
# it changes when the standby station takes over the formation
string station
# sequence number of the issuing station, one per command period
uint64 seq
# mission phase: join, track, sweep, hover, land, done
string phase
# mission time of the command [s], counted from the start of the mission
float64 mission_time
# virtual leader position [m; world frame, ENU, z up]
geometry_msgs/Point position
# virtual leader yaw [rad; about world z]
float64 yaw
# virtual leader velocity [m/s; world frame, ENU], the derivative of position within
# the current leg (zero while holding): the agents' command feed-forward
geometry_msgs/Vector3 velocity
# virtual leader acceleration [m/s^2; world frame, ENU] within the current leg (zero on
# joins, holds and straight tracks; the sweep's centripetal term on sweeps)
geometry_msgs/Vector3 acceleration
# shape in force: triangle, parallelogram, line, polygon, grid, custom (explicit
# offsets), or mission (the offsets of the mission file); during a reshape the
# shape being flown into
string shape
# formation offsets Delta_i in force now [m; world frame, ENU], one per entry of
# members (interpolated while a reshape runs); empty: every agent flies its own
# parameter formation_offset (the paper's fixed offsets)
geometry_msgs/Point[] offsets
# global numbers of the quadcopters the offsets belong to, in the formation's
# agent order (changes when a quadcopter joins or leaves)
uint32[] members
# session of the issuing station: random per station start (never 0 when signed),
# so that a restarted station, whose seq counts from 1 again, is told from a replay
uint64 session
# Ed25519 signature by the issuing station's private key over the canonical
# encoding of every other field, header included (qf_core.signing,
# docs/security.md); all zero: unsigned
uint8[64] signature
