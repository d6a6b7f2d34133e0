# Lockstep sim time (run_mission.py --clock lockstep): a participant is done with a step.
#
# Published on /lockstep/ack only in lockstep runs, after everything the node
# publishes for that step. Before the first step (and after a restart, before
# its first tick) a participant announces itself with the stamp of its clock (0).

# full node name, e.g. /formation1/quad2/plant
string node
# the step finished: its tick t_k [s; sim time, /clock]
builtin_interfaces/Time stamp
# further participants of the same process done with the same step: a composed
# process acknowledges each phase once for all its nodes
string[] nodes
