# The 5 s settle window (sim.max_settle_time_s) of the campaigns before session 13, for runs
# that must pair with theirs (the packaged scenario waits 10 s: default_scenario.yaml).
sim:
  max_settle_time_s: 5.0
