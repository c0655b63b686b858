"""AdaDex: a reproduction suite for "Learning Adaptive Dexterous Grasping from Single Demonstrations".

Data flows one way: demos -> retarget (reference) -> envs/rewards -> rl -> results -> analysis.
"""

__version__ = "0.1.0"
