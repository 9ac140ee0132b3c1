# The fast path (throw.plan_library) with the faster grasp of bench/configs/planner_grasp_fast.yaml
# (the quickest whole /throw measured: bench/results/throw_time_session8.json). Merged over the
# packaged planner.yaml.
throw:
  plan_library: true
grasp:
  descent_speed_m_s: 0.2
  lift_speed_m_s: 0.3
