"""bottleflip contracts: the ROS-free types every package builds on (scenario,
robot model, trajectory and gripper events, release state, camera model,
rotations, target checks) and `msg_conversions`, the one module that converts
them to and from ROS messages."""
