# The release residual calibrated in randomised worlds instead of the nominal one: fitted on the
# 200 randomised rigid throws of seed 43 (bench/results/learning/rigid_2khz_seed43, the no-learning
# run), arm tracking up to 0.2 rad kept (186 throws):
#   python bench/calibrate_release.py --records bench/results/learning/rigid_2khz_seed43/records_nolearn.jsonl \
#       --max-tracking-error-rad 0.2 --out bench/results/randomized/release_residual_randomized_seed43.json
# The randomised worlds' bottles spin 0.037 rad/s more than the nominal residual expects (sem 0.007).
# Measured on the held-out seeds 48 and 49: bench/results/randomized/residual_randomized_seed48/README.md.
release_residual:
  dv_along_m_s: 0.062
  dv_up_m_s: -0.102
  dw_flip_rad_s: -0.014
