# A throw correction learned from earlier landings (issue 14;
# bottleflip_core/throw_correction.py): what the planner is told on top of its
# model. All zero = none.
# Aim shift in the throw frame (d: horizontal unit vector from the robot base to
# the target; lateral = z x d), m: the throw is planned for target + along d + lateral.
float64 aim_along_m
float64 aim_lateral_m
# Added to the release residual's flip rate (actual - commanded pitch rate about
# the flip axis), rad/s: negative = the arm spins the bottle faster.
float64 dw_flip_rad_s
