# The faster grasp (packaged in session 7, withdrawn in session 8): descent 0.2 m/s and lift
# 0.3 m/s peak TCP speed, 3.25 s of sim time instead of 5.44 s, at ~2 % of success
# (docs/ARCHITECTURE.md, "A whole /throw through ROS"). Merged over the packaged planner.yaml:
# python bench/evaluate.py --planner-config bench/configs/planner_grasp_fast.yaml
grasp:
  descent_speed_m_s: 0.2
  lift_speed_m_s: 0.3
