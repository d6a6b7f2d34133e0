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
