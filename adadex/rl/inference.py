"""Load a trained policy for deployment: `load_policy(path, device) -> LoadedPolicy`.

`path` is a run directory (holding checkpoint.pt, as run.py writes under
`runs_dir/<sweep>/<exp>/<env>/seed_<k>/`) or the checkpoint file itself. The actor and its observation
normaliser are rebuilt with `adadex.rl.policy.build_policy` from the checkpoint's `policy_spec`
(written by PPOTrainer since this module exists); older checkpoints without it are read from their
tensor shapes, with the AdaDex action bounds (adadex.envs.agent ARM_DELTA / HAND_DELTA).

`LoadedPolicy.act(obs [B, obs_dim]) -> action [B, act_dim]` runs the very actor module that
evaluation uses under `ExplorationType.DETERMINISTIC`, after the stored normaliser: tanh of the TanhNormal
mean rescaled into the action bounds, or the Normal's mean clipped to them (policy_spec "action_dist";
env units: joint-position deltas in rad).
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch

from adadex.rl.checkpoint import CKPT_NAME

_MLP_KEY = re.compile(r"^module\.0\.module\.mlp\.(\d+)\.weight$")


class PolicyLoadError(ValueError):
    """A missing or unreadable checkpoint; the message is one line."""


def _resolve(path: str | Path) -> Path:
    p = Path(path).expanduser()
    if p.is_dir():
        p = p / CKPT_NAME
        if not p.is_file():
            raise PolicyLoadError(f"no {CKPT_NAME} in run directory {p.parent}")
    elif not p.is_file():
        raise PolicyLoadError(f"checkpoint not found: {p}")
    return p


def _legacy_spec(actor_sd: dict[str, torch.Tensor], where: Path) -> dict[str, Any]:
    """policy_spec of a checkpoint written before policy_spec existed: sizes from the weights."""
    layers = sorted((int(m.group(1)), v) for k, v in actor_sd.items() if (m := _MLP_KEY.match(k)))
    if not layers:
        raise PolicyLoadError(f"{where}: actor weights not recognised (no mlp layers)")
    ws = [v for _, v in layers]
    act_dim = int(ws[-1].shape[0])
    if act_dim != 13:
        raise PolicyLoadError(f"{where}: no policy_spec and act_dim {act_dim} != 13: action bounds unknown")
    from adadex.envs.agent import ARM_DELTA, HAND_DELTA

    low = [-ARM_DELTA] * 7 + [-HAND_DELTA] * 6
    dist = "normal" if "module.0.module.act_half" in actor_sd else "tanh_normal"  # the Normal keeps its box
    return {"version": 0, "obs_dim": int(ws[0].shape[1]), "act_dim": act_dim, "action_dist": dist,
            "actor_hidden": [int(w.shape[0]) for w in ws[:-1]], "critic_hidden": [int(w.shape[0]) for w in ws[:-1]],
            "init_log_std": -0.5, "norm_obs": True, "norm_clip": 10.0,
            "action_low": low, "action_high": [-v for v in low], "env": {}}


@dataclass
class LoadedPolicy:
    """A trained actor + normaliser, ready to act deterministically."""

    actor: Any  # torchrl ProbabilisticActor (the module evaluate() calls)
    norm: Any  # adadex.rl.normalizer.RunningNorm (inside the actor, applied first)
    spec: dict[str, Any]
    path: Path
    device: torch.device
    global_step: int | None = None

    @property
    def obs_dim(self) -> int:
        return int(self.spec["obs_dim"])

    @property
    def act_dim(self) -> int:
        return int(self.spec["act_dim"])

    @property
    def task(self) -> str | None:
        return (self.spec.get("env") or {}).get("task")

    @property
    def observes_reward_state(self) -> bool:
        """Trained on observations that end with the trajectory reward's state (env.observe_reward_state)."""
        return bool((self.spec.get("env") or {}).get("observe_reward_state", False))

    @property
    def reference_hash(self) -> str | None:
        """Content hash of the reference it was trained to follow (RobotReference.content_hash); None when
        the checkpoint predates that record."""
        return self.spec.get("reference_hash")

    @property
    def horizon(self) -> int | None:
        h = (self.spec.get("env") or {}).get("horizon")
        return None if h is None else int(h)

    def check_trained_for(self, task: str, horizon: int | None = None, reference_hash: str | None = None) -> None:
        """PolicyLoadError (one line naming both) when the checkpoint records another task, another episode
        length than `horizon` or another reference than `reference_hash`: its observation (reward state, progress =
        step / horizon) and its start are those of its own task, horizon and reference. A value the checkpoint does
        not record (written before policy_spec or its reference_hash) passes."""
        got = [(k, mine, want) for k, mine, want in (("task", self.task, task), ("horizon", self.horizon, horizon),
                                                     ("reference", self.reference_hash, reference_hash))
               if mine is not None and want is not None and mine != want]
        if got:
            raise PolicyLoadError(f"checkpoint {self.path} was trained with " + ", ".join(f"{k} {m}" for k, m, _ in got)
                                  + "; asked for " + ", ".join(f"{k} {w}" for k, _, w in got))

    @torch.no_grad()
    def act(self, obs: Any) -> torch.Tensor:
        """obs [B, obs_dim] (or [obs_dim]) -> deterministic action [B, act_dim] (or [act_dim]), env units."""
        from tensordict import TensorDict
        from torchrl.envs.utils import ExplorationType, set_exploration_type

        x = torch.as_tensor(obs, dtype=torch.float32, device=self.device)
        single = x.ndim == 1
        x = x.reshape(1, -1) if single else x.reshape(-1, x.shape[-1])
        if x.shape[-1] != self.obs_dim:
            raise ValueError(f"policy {self.path} expects observations of size {self.obs_dim}, got {x.shape[-1]}")
        td = TensorDict({"observation": x}, batch_size=[x.shape[0]], device=self.device)
        with set_exploration_type(ExplorationType.DETERMINISTIC):
            a = self.actor(td)["action"]
        if self.spec.get("action_dist", "tanh_normal") == "normal":  # the Normal's mean: clipped as the env clips it
            low = torch.as_tensor(self.spec["action_low"], dtype=a.dtype, device=a.device)
            high = torch.as_tensor(self.spec["action_high"], dtype=a.dtype, device=a.device)
            a = torch.maximum(torch.minimum(a, high), low)
        return a[0] if single else a

    __call__ = act


def load_policy(path: str | Path, device: str | torch.device = "cpu") -> LoadedPolicy:
    """Rebuild the actor + normaliser of a run.py checkpoint (run dir or file); errors are one line."""
    from torchrl.data import Bounded

    from adadex.rl.policy import build_policy

    ckpt = _resolve(path)
    dev = torch.device(device)
    try:
        st = torch.load(ckpt, map_location=dev, weights_only=False)
    except Exception as e:  # noqa: BLE001 - any unreadable file: one line
        msg = str(e).splitlines()[0] if str(e) else type(e).__name__
        raise PolicyLoadError(f"cannot read checkpoint {ckpt}: {msg[:200]}") from None
    if not isinstance(st, dict) or "actor" not in st:
        raise PolicyLoadError(f"{ckpt} is not an adadex PPO checkpoint (no 'actor' entry)")
    spec = st.get("policy_spec") or _legacy_spec(st["actor"], ckpt)
    low = torch.tensor(spec["action_low"], dtype=torch.float32, device=dev)
    high = torch.tensor(spec["action_high"], dtype=torch.float32, device=dev)
    action_spec = Bounded(low=low[None], high=high[None], shape=(1, low.numel()), dtype=torch.float32, device=dev)
    actor, _critic, norm = build_policy(int(spec["obs_dim"]), action_spec, list(spec["actor_hidden"]),
                                        list(spec["critic_hidden"]), init_log_std=float(spec["init_log_std"]),
                                        norm_obs=bool(spec["norm_obs"]), device=dev,
                                        action_dist=str(spec.get("action_dist", "tanh_normal")))
    norm.clip = float(spec.get("norm_clip", norm.clip))
    try:
        actor.load_state_dict(st["actor"])
        if st.get("norm") is not None:
            norm.load_state_dict(st["norm"])
    except (RuntimeError, KeyError) as e:
        raise PolicyLoadError(f"{ckpt}: weights do not match the stored policy spec: {str(e).splitlines()[0][:200]}") from None
    actor.eval()
    gs = st.get("global_step")
    return LoadedPolicy(actor=actor, norm=norm, spec=dict(spec), path=ckpt, device=dev,
                        global_step=None if gs is None else int(gs))


__all__ = ["LoadedPolicy", "PolicyLoadError", "load_policy"]
