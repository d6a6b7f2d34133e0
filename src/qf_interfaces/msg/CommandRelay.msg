# A quadcopter passes on the command it received directly from its ground
# station, for a neighbour whose own link is lost (paper, Section 3).

# stamp: when the relaying agent sent it (agent clock); frame_id: world
std_msgs/Header header
# number of the relaying quadcopter (global numbering, 1..7 in the paper)
uint32 relayed_by
# position of the relaying quadcopter [m; world frame], for the metric
# neighbour test ||d||_2 < delta (paper, eq. 1)
geometry_msgs/Point relayer_position
# the command exactly as the relaying agent received it on its uplink
VirtualLeaderCommand command
# Ed25519 signature by the relaying quadcopter's own private key over the
# canonical encoding of every other field, header and the whole command (with
# its station signature) included (qf_core.signing, docs/security.md); all
# zero: unsigned
uint8[64] relayer_signature
