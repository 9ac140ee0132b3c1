# Result of the perception node for one frame.
uint8 OK=0
uint8 NOT_VISIBLE=1
uint8 BAD_IMAGE=2
uint8 STALE_INPUT=3

std_msgs/Header header
uint8 status
# "ok", "not visible", "bad image", "stale joint states", ... with the reason.
string message
# Cap pose in world (position of the cap's top centre; orientation z along the
# bottle axis) with its covariance (m^2, rad^2).
geometry_msgs/PoseWithCovariance cap
# Unit bottle axis (base to cap) in world, and its tilt from vertical, rad.
geometry_msgs/Vector3 axis
float64 tilt
# Number of depth points used for the cap and bottle fits.
int32 cap_points
int32 bottle_points
