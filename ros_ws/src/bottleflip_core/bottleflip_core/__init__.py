"""bottleflip contracts: the ROS-free types every package builds on (typed
scenario, robot model, trajectory and gripper events, release state, bottle
states and throw outcomes, camera model, image codec, rotations, target
checks) and `msg_conversions`, the one module that converts them to and from
ROS messages."""
