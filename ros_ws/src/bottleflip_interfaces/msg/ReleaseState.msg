# State of the bottle at release and what it should do in flight.
# Frames: world (robot base, z up). Bottle frame B: origin at the centre of the
# base disc, z along the axis towards the cap.

# X_WB: pose of the bottle frame in world at release.
geometry_msgs/PoseStamped pose
# V_WB: spatial velocity of the bottle in world: angular velocity (rad/s) and the
# linear velocity (m/s) of the bottle's centre of mass.
geometry_msgs/Twist velocity
# Centre of mass position at release, world frame, metres.
geometry_msgs/Point com_position
# Time from release to the first contact with the target platform, s.
float64 flight_time
# Number of full flips in flight.
int32 flips
# Tilt of the bottle axis past upright at first contact, rad, signed about the
# flip axis: positive = over-rotated (leading edge first).
float64 impact_angle
# Bottle-frame origin where the bottle's footprint should settle, world, metres.
geometry_msgs/Point landing_point
# Predicted velocity of the centre of mass just before impact, world, m/s.
geometry_msgs/Vector3 impact_velocity
# Robustness margins of the plan: the largest release-time error (s) and
# release-speed error (m/s) for which the landing model still predicts success.
float64 release_time_tolerance
float64 velocity_tolerance
# Planned spin about the flip axis at first contact, rad/s: a bottle whose water
# slides turns slower at the end of its flight than at release. 0 = the
# release's (a rigid bottle).
float64 impact_spin_rate
