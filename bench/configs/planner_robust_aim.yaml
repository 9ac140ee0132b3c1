# planner.yaml's release attempts with robust aiming on (release/robust_aim.py):
# each attempt's release is re-solved for a flip 3-9 deg above its bound and
# impact biases -1.5..4.5 deg, and the aim with the largest smallest margin
# under the measured release scatter is kept. For campaigns:
#   python bench/evaluate.py ... --planner-config bench/configs/planner_robust_aim.yaml
throw:
  attempts:
    - name: arm vf 0.97 flip 306 robust
      release_velocity_fraction: 0.97
      flip_margin_deg: 54.0
      swing_velocity_fraction: 0.975
      robust_aim: true
    - name: arm vf 0.97 robust
      release_velocity_fraction: 0.97
      swing_velocity_fraction: 0.975
      robust_aim: true
    - name: arm vf 0.97 centred
      release_velocity_fraction: 0.97
      impact_bias_deg: 0.0
      swing_velocity_fraction: 0.975
