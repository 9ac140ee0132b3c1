# The tilted cap grasp (planner_tilted_cap.yaml) for the iiwa 14, whose one-flip releases need
# 88-97 % of its joint velocity limits with that grasp (bench/results/frontier_bound_sites.json;
# 0.92 at 2.25 m, z -0.3 m with the planner's margins) and none with the top-down one. At the
# packaged 97 % the swing (97.5 %) has no headroom left and most solves fail on the joint
# velocity limit (seed 924), so the releases here leave it some; the swing gets a longer CPU
# budget and the throw a longer planning budget (campaign use; the packaged planner.yaml keeps 20 s).
# python bench/evaluate.py --profile iiwa14 --planner-config bench/configs/planner_tilted_cap_iiwa14.yaml --height -0.3 -0.3 --distance 2.0 2.5
grasp:
  tilt_rad: 0.8377580409572781
  tcp_below_cap_top_m: 0.005
throw:
  max_plan_time_s: 90.0
  swing_max_cpu_time_s: 6.0
  headroom_velocity_fraction: 0.93
  headroom_retry: next
  attempts:
    - name: tilted vf 0.95 flip 306
      release_velocity_fraction: 0.95
      flip_margin_deg: 54.0
      swing_velocity_fraction: 0.975
    - name: tilted vf 0.97
      release_velocity_fraction: 0.97
      swing_velocity_fraction: 0.975
