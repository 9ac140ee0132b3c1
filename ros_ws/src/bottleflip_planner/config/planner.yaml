# Planner settings: the one definition of each (loaded and checked once by
# bottleflip_planner/planner_config.py; an unknown key is an error naming it).
# The planner node reads this file, or the one its `planner_config` parameter
# names (merged over this one, so a user's file only needs what it changes).

# Where a throw target (target platform top centre, world frame) may be.
# /plan_throw, /plan_release, the in-process backend and the release NLPs all
# check a target against these (bottleflip_core/targets.py).
targets:
  min_distance_m: 1.0        # from the base z-axis; DESIGN.md: the platform is 1.0 m or more away
  max_distance_m: 4.0        # beyond any arm's reach here; the release planner finds the real edge
  max_azimuth_deg: 90.0      # |azimuth| about the base z-axis (0 = +x)
  min_height_m: -0.6         # platform top height
  max_height_m: 0.6

# Release residual (bottleflip_planner/release/residual.py): the bottle's free
# flight minus the state the arm holds it in at the release instant, in the
# throw frame (along the horizontal throw direction, up, about the flip axis
# z x d). The planner commands the arm "planned - residual". Calibrated by
# bench/calibrate_release.py at 2 kHz physics (bench/results/release_residual.json:
# pitch-rate sd 0.028 rad/s; at 1 kHz it was 0.058 / -0.109 / 0.035 with sd
# 0.077 rad/s, bench/results/release_residual_1khz.json).
release_residual:
  dv_along_m_s: 0.061
  dv_up_m_s: -0.110
  dw_flip_rad_s: 0.023

# The grasp's motion near the bottle (grasp/grasp_plan.py GraspOptions): peak TCP
# speed of the descent onto the cap with the fingers open and of the lift after
# closing, both rest-to-rest and within the 0.5 m/s^2 near-bottle acceleration.
# 0.08 / 0.15 m/s: the grasp takes 5.44 s of sim time. Faster is possible and
# checked (0.2 / 0.3 m/s: 3.25 s, bench/configs/planner_grasp_fast.yaml) but costs
# success: over the same 320 throws 318 landed with these speeds and 312 with
# 0.2 / 0.3, over 200 others 198 and 195 with a fast descent alone (the extra
# misses fell over-rotated; docs/ARCHITECTURE.md, "A whole /throw through ROS").
grasp:
  descent_speed_m_s: 0.08
  lift_speed_m_s: 0.15

# /plan_throw: the release settings tried in order; the first that also yields
# a swing wins. With the release residual compensated one flip needs 95-97 % of
# the joint velocity limits at release; the swing may run at 97.5 % (the
# simulated controller only brakes above 100 %). The first attempt plans a
# 306 deg flip (flip margin 54 deg, 2 deg less than the arm-aware NLP's
# default): over 200 throws it removed the flips ending just under the 300 deg
# bound (6 of 200 with 304 deg first) at the same success rate. The last aims
# at the stable window's centre. Unset release options keep the arm-aware
# release NLP's defaults (release/arm_nlp.py ARM_DEFAULTS).
throw:
  max_plan_time_s: 20.0      # wall-time budget of one /plan_throw over its attempts
  # swing_max_cpu_time_s: 2.0  # CPU-time budget of one swing IPOPT solve, s (unset: swing_nlp.SwingOptions')
  # The swing's release configuration: search (global IK search, 0.5-1.5 s) or local
  # (refined from q_start, home_q and the release NLP's own, 0.2-0.6 s); and a platform
  # height new to the release NLP warm-started from the nearest solved height instead of
  # canonical targets (1.5-3 s). Both measured by bench/bench_plan.py (docs/ARCHITECTURE.md,
  # "Planning time").
  # release_configuration: search
  # release_warm_start_other_heights: false
  # A bottle new to the release NLP (the identified one of a throw) starts from the first
  # bottle's solutions at that height (the nominal one's: the target check plans it first);
  # false: from its own canonical warm-up (python bench/bench_identified_plan.py --warm-start first_bottle own: both).
  # release_warm_start_from_first_bottle: true
  # The fast path (bottleflip_planner/plan_library.py, issue 15): a solved throw of the plan
  # library (config/plan_library/, bench/build_plan_library.py) turned and deformed onto the
  # target, verified by the swing's dense check; the NLP is the fallback. Measured by
  # bench/bench_plan.py --variants search,fast (docs/ARCHITECTURE.md, "Planning time").
  # plan_library: false
  # At most this many deformed library throws (nearest first) are verified before the NLP plans.
  # plan_library_max_checks: 3
  # A release whose arm is the shoulder-flipped twin (base joint turned away from the target,
  # the arm leaning back over its base) goes to the next attempt without a swing solve: no
  # swing to one was found (its wind-up folds the wrist onto the forearm). The release NLP
  # returns one only without a start for the target (a direct /plan_throw of an identified
  # bottle, low COM, ~2.0 m); in whole throws the target check gives it one, and the guard
  # acted in none of 400 held-out throws. docs/ARCHITECTURE.md, "Plan failures in randomised worlds".
  # skip_flipped_releases: true
  # When every attempt has failed, those whose swing failed are planned once more, in order,
  # with their release at this fraction of the joint velocity limits (when below their own),
  # within max_plan_time_s. The release NLP spends whatever fraction it is given (its cost
  # prefers a higher flight that spins less), so at 0.97 the swing must bring joints 2, 4 and 6
  # to 97 % of their limits at once; at 0.90 the same targets have releases with as much landing
  # margin, and the swing solves where it hit its CPU cap (low-COM bottles at 2.0-2.1 m). A throw
  # the attempts plan is planned as without it. null: no retry.
  # docs/ARCHITECTURE.md, "Plan failures in randomised worlds".
  headroom_velocity_fraction: 0.90
  # Where that retry runs: last (after every attempt has failed) or next (right after the
  # attempt whose swing failed, before the next attempt). In loaded campaigns `last` never ran:
  # the attempts' failing swings used up max_plan_time_s first (seeds 55 and 56). `next` plans
  # more throws, but its vf 0.90 releases fall more often than the vf 0.97 attempts they displace
  # (31 vs 35 of the same 41 throws landed, held-out seeds 53 and 57; seed 57 with learning:
  # 183/200 next, 186/200 last; bench/results/learning/rigid_retry_next_seed57/README.md).
  # headroom_retry: last
  attempts:
    - name: arm vf 0.97 flip 306
      release_velocity_fraction: 0.97   # of the joint velocity limits at release
      flip_margin_deg: 54.0             # | |w| T - 360 deg flips | bound
      swing_velocity_fraction: 0.975    # of the joint velocity limits during the swing
    - name: arm vf 0.97
      release_velocity_fraction: 0.97
      swing_velocity_fraction: 0.975
    - name: arm vf 0.97 centred
      release_velocity_fraction: 0.97
      impact_bias_deg: 0.0              # aim at the stable window's centre
      swing_velocity_fraction: 0.975
