# throw.skip_flipped_releases as packaged (true), named explicitly: the "on" side of the A/B in
# bench/results/randomized/flip_skip_seed48/. Merged over the packaged planner.yaml.
throw:
  skip_flipped_releases: true
