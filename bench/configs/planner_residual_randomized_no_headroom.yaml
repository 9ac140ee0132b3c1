# planner_residual_randomized.yaml without the headroom retry (throw.headroom_velocity_fraction:
# null): the planner as it was before the retry, for side-by-side campaigns
# (bench/results/learning/rigid_headroom_seed53/README.md).
release_residual:
  dv_along_m_s: 0.062
  dv_up_m_s: -0.102
  dw_flip_rad_s: -0.014
throw:
  headroom_velocity_fraction: null
