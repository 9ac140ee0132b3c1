# The fast path (throw.plan_library) with the grasp speeds of bench/configs/planner_grasp_slow.yaml:
# the plan library's campaign side by side with that config on the same seeds (only the
# throw planning differs). Merged over the packaged planner.yaml:
# python bench/evaluate.py --planner-config bench/configs/planner_plan_library_grasp_slow.yaml
throw:
  plan_library: true
grasp:
  descent_speed_m_s: 0.08
  lift_speed_m_s: 0.15
