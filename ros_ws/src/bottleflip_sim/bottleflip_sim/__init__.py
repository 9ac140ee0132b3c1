"""bottleflip simulator: the PyBullet world (scene, controller, gripper, trajectory
execution, throw outcome, camera; no ROS) and the sim node."""
