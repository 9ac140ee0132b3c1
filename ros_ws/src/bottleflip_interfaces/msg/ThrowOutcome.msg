# Outcome of one throw, measured in the simulator (see DESIGN.md, "Success").
std_msgs/Header header
bool success
# Axis within the upright tolerance of vertical after settling.
bool upright
# Footprint fully on the target platform top after settling.
bool on_target
# Cumulative rotation about the flip axis between release and first impact, rad.
float64 flip_angle
# Horizontal distance of the settled bottle base centre from the platform top centre, m.
float64 landing_error
# Angle of the settled bottle axis from vertical, rad.
float64 tilt
# Time from first impact until the bottle is at rest, s.
float64 settle_time
# Empty on success, else a short reason: "no_release", "missed_platform",
# "fell_over", "wrong_flip_count", "not_settled", "dropped_before_release", ...
string failure_reason
# Settled pose of the bottle frame in world.
geometry_msgs/Pose final_pose
# Actual bottle state at the release event.
ReleaseState release_actual
# Slip of the bottle in the gripper from grasp to release: translation (m) and rotation (rad).
float64 slip_translation
float64 slip_rotation
# Flight time from release to first impact, s.
float64 flight_time
uint32 seed
