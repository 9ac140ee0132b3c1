# The grasp speeds packaged in planner.yaml (GraspOptions' defaults too): descent 0.08 m/s,
# lift 0.15 m/s peak TCP speed, 5.44 s of sim time. Kept as the explicit "slow" side of the
# grasp-speed A/Bs in bench/results/grasp_speed/ (their commands name this file). Merged over
# the packaged planner.yaml: python bench/evaluate.py --planner-config bench/configs/planner_grasp_slow.yaml
grasp:
  descent_speed_m_s: 0.08
  lift_speed_m_s: 0.15
