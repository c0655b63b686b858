"""adadex.envs: the ManiSkill3 task `AdaDexGrasp-v0`, the fixed xArm7+Ability agent, object builders.

Importing this package is cheap; mani_skill is imported on first use of make_env or the submodules.
"""

from adadex.envs.registry import ENV_TASKS, SKILL_TASKS, TASKS, reference_schedule, task_object
from adadex.envs.spec import EnvSpec
from adadex.envs.tasks import make_env, render_camera_image

ENV_ID = "AdaDexGrasp-v0"

__all__ = ["EnvSpec", "TASKS", "ENV_TASKS", "SKILL_TASKS", "ENV_ID", "make_env", "task_object", "reference_schedule", "render_camera_image"]
