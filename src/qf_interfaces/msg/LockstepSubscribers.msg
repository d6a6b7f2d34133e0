# Lockstep sim time (run_mission.py --clock lockstep): how many subscriptions each topic has.
#
# Published on /lockstep/subscribers (reliable, transient local, depth 1) by the
# lockstep clock before the first step, and again whenever it restarts a node
# (counted over the nodes then alive). A participant announces itself only once
# each of its publishers on a listed topic is matched with at least that many
# subscriptions, so no subscriber (the recorder included) misses its first
# message, not even after a restart.

# topic names, e.g. /formation1/quad2/control
string[] topics
# subscriptions each topic has once the graph is up, one per entry of topics
uint32[] counts
