# planner_residual_randomized.yaml with a 40 s planning budget instead of 20 s (throw.max_plan_time_s):
# in water worlds the attempts use up 20 s before the headroom retry can run
# (bench/results/learning/slosh_headroom_seed54/README.md).
release_residual:
  dv_along_m_s: 0.062
  dv_up_m_s: -0.102
  dw_flip_rad_s: -0.014
throw:
  max_plan_time_s: 40.0
