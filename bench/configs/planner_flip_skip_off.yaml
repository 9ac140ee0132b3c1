# The planner before throw.skip_flipped_releases: a release whose arm is the shoulder-flipped
# twin (base joint turned away from the target) goes to the swing NLP like any other. The "off"
# side of the A/B in bench/results/randomized/flip_skip_seed48/. Merged over the packaged
# planner.yaml: python bench/evaluate.py --planner-config bench/configs/planner_flip_skip_off.yaml
throw:
  skip_flipped_releases: false
