# The mirrored tilt (-48 deg) of planner_tilted_cap_iiwa14.yaml, for targets at positive azimuths
# (the +48 deg grasp planned none there: bench/results/tilted_grasp/). The iiwa 14, whose one-flip releases need
# 88-97 % of its joint velocity limits with that grasp (bench/results/frontier_bound_sites.json)
# and none with the top-down one: the swing gets a longer CPU budget and the throw a longer
# planning budget (campaign use; the packaged planner.yaml keeps 20 s).
# python bench/evaluate.py --profile iiwa14 --planner-config bench/configs/planner_tilted_cap_iiwa14.yaml --height -0.3 -0.3 --distance 2.0 2.5
grasp:
  tilt_rad: -0.8377580409572781
  tcp_below_cap_top_m: 0.005
throw:
  max_plan_time_s: 60.0
  swing_max_cpu_time_s: 6.0
