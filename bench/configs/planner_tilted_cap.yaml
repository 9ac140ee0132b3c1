# The cap grasped with the gripper tilted 48 deg about its pad normal, 5 mm higher on the cap
# (bottleflip_planner/grasp/grasp_family.py; issue 12). The bound over the grasp family
# (bench/results/frontier_bound_sites.json) finds one-flip throws with ~12 % less joint speed
# this way than with the top-down grasp, and the iiwa 14's only ones.
# Merged over the packaged planner.yaml: python bench/evaluate.py --planner-config bench/configs/planner_tilted_cap.yaml
grasp:
  tilt_rad: 0.8377580409572781
  tcp_below_cap_top_m: 0.005
