"""adadex.rl: TorchRL adapter for ManiSkill, PPO trainer, evaluation, checkpoints, results.

Modules: torchrl_env (EnvBase adapter + factories), policy, normalizer, ppo (PPOTrainer),
evaluate (test protocol), checkpoint, results (results contract), logging (TensorBoard tags),
inference (`load_policy(path, device) -> LoadedPolicy` for deployment).
Heavy imports stay in the submodules (torch/torchrl load on first use of load_policy).
"""

from __future__ import annotations

from typing import Any


def load_policy(path: Any, device: Any = "cpu") -> Any:
    """Rebuild a trained actor + normaliser from a run dir or checkpoint.pt; see adadex.rl.inference."""
    from adadex.rl.inference import load_policy as _load

    return _load(path, device=device)


__all__ = ["LoadedPolicy", "PolicyLoadError", "load_policy"]


def __getattr__(name: str) -> Any:  # lazy: LoadedPolicy, PolicyLoadError
    if name in ("LoadedPolicy", "PolicyLoadError"):
        from adadex.rl import inference

        return getattr(inference, name)
    raise AttributeError(f"module 'adadex.rl' has no attribute {name!r}")
