"""bottleflip planner: release state (`release`), swing (`swing`), grasp
(`grasp`) and kinematics (`kinematics`), with `throw_planner` joining release
and swing; `planner_node` is the ROS adapter. No ROS in the libraries."""
