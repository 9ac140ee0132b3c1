"""bottleflip planner: release state, swing and grasp planning (no ROS in the libraries)."""
