"""bottleflip simulator: scenario, robot model, PyBullet world (no ROS) and the sim node."""
