"""How a node says it is alive, and how fast its death is noticed (no ROS import).

The simulator, perception and planner nodes each create, as the last step of
their start-up (after their services; the planner after its warm-up), a
publisher on ALIVE_TOPICS[name] (std_msgs/Empty) whose QoS has liveliness
AUTOMATIC with lease LEASE_S. It never publishes a message: the DDS layer
asserts the writer's liveliness by itself (every 2/3 of the lease, from its
own thread, so also while the node's Python thread is busy in a long solve or
a trajectory), and a subscriber that asks for the same lease gets a
"liveliness changed" event when the lease lapses. So "alive" means the
process runs and has finished starting; its loss means it died (or was
frozen) - not merely that it is slow.

Measured on this machine (Fast DDS, SHM transport, a node killed with
SIGKILL, bench/bench_death_detection.py, bench/results/death_detection*.json):
the liveliness event came 0.4-1.0 s after the kill with the 1 s lease, also
when the victim's Python thread was busy; the ROS graph (get_node_names,
count_publishers, and so service_is_ready) kept the dead node for 19.9 s with
Fast DDS's default participant lease and 4.4-5.0 s with the 5 s lease of
scripts/fastdds_profile.xml. A service is also listed by
`get_service_names_and_types` when only a *client* of it exists, so "the
service is listed" never meant "the server is up" (count_services does).
"""
from __future__ import annotations

LEASE_S = 1.0   # liveliness lease of the alive topics, s (asserted every 2/3 of it)
ALIVE_TOPICS = {'sim': 'sim/alive', 'perception': 'perception/alive', 'planner': 'planner/alive'}
