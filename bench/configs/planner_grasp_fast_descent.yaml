# The fast descent onto the cap (0.2 m/s, as packaged since session 7) with the slow lift of
# before (0.15 m/s): which half of the faster grasp costs success? Merged over the packaged
# planner.yaml: python bench/evaluate.py --planner-config bench/configs/planner_grasp_fast_descent.yaml
grasp:
  descent_speed_m_s: 0.2
  lift_speed_m_s: 0.15
