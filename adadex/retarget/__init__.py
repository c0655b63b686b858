"""Human demo -> robot reference: fingertip retargeting, arm IK, minimum-jerk smoothing."""

from adadex.retarget.reference import RobotReference, ReferenceError

__all__ = ["RobotReference", "ReferenceError"]
