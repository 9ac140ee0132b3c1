# The tilted cap grasp of planner_tilted_cap.yaml with the releases at 85 % of the joint
# velocity limits (the bound over the grasp family needs 69-80 % at 1.0-3.0 m for the iiwa 7:
# bench/results/frontier_bound_sites.json), so the swing has headroom to reach them.
# Merged over the packaged planner.yaml.
grasp:
  tilt_rad: 0.8377580409572781
  tcp_below_cap_top_m: 0.005
throw:
  headroom_velocity_fraction: 0.80
  attempts:
    - name: tilted vf 0.85 flip 306
      release_velocity_fraction: 0.85
      flip_margin_deg: 54.0
      swing_velocity_fraction: 0.975
    - name: tilted vf 0.85
      release_velocity_fraction: 0.85
      swing_velocity_fraction: 0.975
