# @package _global_
# [ours] The robot starts clear of every pose of the range: the pre-approach reference (env.reference=v4, the
# shipped reference with adadex.retarget.preapproach's segment in front, written by
# `python -m adadex.envs.start_clearance`), an episode longer by the segment's 16 control steps (0.8 s; the demo's
# part keeps its 4 s), and the start check an assertion that counts (start_check: count, test_start_violations,
# 0 expected) instead of a redraw. The same start for every method: python run.py +exp=<preset> start=preapproach
env:
  reference: v4
  horizon: 96  # adadex.envs.spec.HORIZON + PreApproachSettings.steps (a test keeps them in step)
  kwargs:
    start_check: count
