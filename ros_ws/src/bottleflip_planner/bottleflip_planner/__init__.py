"""bottleflip planner: release state (`release`), swing (`swing`), grasp
(`grasp`) and kinematics (`kinematics`); `throw_planner` joins release and
swing, `planner_config` loads config/planner.yaml (every planner setting,
once), `planner_services` is the node's ROS-free core and `planner_node` the
ROS adapter."""
