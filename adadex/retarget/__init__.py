"""Human demo -> robot reference: fingertip retargeting, arm IK, minimum-jerk smoothing."""

from adadex.retarget.reference import ReferenceError, RobotReference


def build_reference(demo, settings=None, demo_sha256=None):
    """HumanDemo -> RobotReference (see adadex.retarget.build.build_reference)."""
    from adadex.retarget.build import build_reference as _build

    return _build(demo, settings, demo_sha256)


def load_reference(name_or_path, settings=None):
    """Shipped demo name -> cached RobotReference (rebuilt when missing or stale); or a reference .npz path."""
    from adadex.retarget.build import load_reference as _load

    return _load(name_or_path, settings)


def __getattr__(name):
    if name == "RetargetSettings":
        from adadex.retarget.build import RetargetSettings

        return RetargetSettings
    raise AttributeError(f"module 'adadex.retarget' has no attribute {name!r}")


__all__ = ["RobotReference", "ReferenceError", "RetargetSettings", "build_reference", "load_reference"]
