"""Deployment: sim rollout from an estimated object pose -> joint trajectory for a tracking controller."""

from adadex.deploy.export import (
    DeployError,
    export_trajectory,
    load_object_pose,
    load_trajectory,
    matrix_to_pose7,
    replay_trajectory,
    validate_pose_matrix,
)

__all__ = ["DeployError", "export_trajectory", "load_object_pose", "load_trajectory", "matrix_to_pose7",
           "replay_trajectory", "validate_pose_matrix"]
