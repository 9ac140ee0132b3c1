# The grasp speeds before session 7 (GraspOptions' defaults: descent 0.08 m/s, lift 0.15 m/s
# peak TCP speed; the grasp took 5.44 s of sim time instead of 3.25 s). Merged over the
# packaged planner.yaml: python bench/evaluate.py --planner-config bench/configs/planner_grasp_slow.yaml
grasp:
  descent_speed_m_s: 0.08
  lift_speed_m_s: 0.15
