# The /plan_throw fast path on (issue 15): a plan-library throw deformed onto the target,
# verified by the swing's dense check, the NLP the fallback (bottleflip_planner/plan_library.py).
# Merged over the packaged planner.yaml: python bench/evaluate.py --planner-config bench/configs/planner_plan_library.yaml
throw:
  plan_library: true
