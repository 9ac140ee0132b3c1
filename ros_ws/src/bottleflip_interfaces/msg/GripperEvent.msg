# A timed gripper command on the same time axis as a JointTrajectory
# (time_from_start is measured from the trajectory's start).
uint8 OPEN=0
uint8 CLOSE=1

builtin_interfaces/Duration time_from_start
uint8 command
# Target finger opening (distance between the pads), metres. OPEN: width to open to;
# CLOSE: ignored (the fingers close until the force is reached).
float64 width_m
# Grip force for CLOSE, newtons (at most the gripper's limit, 80 N for the WSG 50).
float64 force_n
# True on the OPEN event that releases the bottle in a throw: the simulator
# reports the bottle's actual state at this instant.
bool is_release
