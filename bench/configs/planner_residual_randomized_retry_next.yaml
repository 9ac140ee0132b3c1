# planner_residual_randomized.yaml with the headroom retry right after the attempt whose swing
# failed (throw.headroom_retry: next) instead of after every attempt (the packaged `last`):
# in loaded campaigns the packaged retry never ran, the 20 s budget was used up by the attempts'
# failing swings first (bench/results/learning/rigid_fall_aim_seed56/README.md).
# The side-by-side run: bench/results/learning/rigid_retry_next_seed57/README.md.
release_residual:
  dv_along_m_s: 0.062
  dv_up_m_s: -0.102
  dw_flip_rad_s: -0.014
throw:
  headroom_retry: next
