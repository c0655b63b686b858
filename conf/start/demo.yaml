# @package _global_
# The robot starts at the reference's first frame, the demo's start, a few cm from the object (the default): a
# sigma > 0 pose whose object would start inside the robot is drawn again (docs/envs.md, "Initial poses inside
# the robot"). Sets nothing: the defaults of adadex.config.EnvConf.
