"""Rendering: the selector's camera image (needs a Vulkan device; Mesa lavapipe works on CPU)."""

from __future__ import annotations

import numpy as np
import pytest

from adadex.envs import make_env, render_camera_image
from adadex.envs.tasks import vulkan_device_reason

_REASON = vulkan_device_reason()


@pytest.mark.render
@pytest.mark.skipif(_REASON is not None, reason=_REASON or "")
def test_render_camera_image(envs_common):
    env = make_env("bleach_pose1", reference=envs_common.fk_reference("bleach_pose1", "bleach"), render_mode="rgb_array", seed=0)
    img = render_camera_image(env)
    assert img.ndim == 3 and img.shape[2] == 3 and img.dtype == np.uint8 and img.std() > 1.0
    env.close()
