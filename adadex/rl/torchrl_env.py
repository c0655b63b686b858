"""TorchRL `EnvBase` adapter over a batched ManiSkill3 env (TorchRL has no ManiSkill wrapper).

Conventions (TorchRL's):
- batch_size = [num_envs]; keys: "observation", "action", ("next", "reward"), done/terminated/truncated.
- The adapter never auto-resets inside `_step`. TorchRL's `step_and_maybe_reset` (used by the
  Collector) calls `_reset` with a "_reset" mask for finished sub-envs, so ("next", "observation")
  holds the *final* observation of a finished episode and the root of the following step holds the
  reset observation. GAE then bootstraps on `truncated` (time limit) and not on `terminated`.
- `truncated` = the wrapped env's truncation OR our own step counter reaching `horizon`.
- Per-step info is copied under ("next", "info", ...): success, demo_progress, contact
  (thumb + >= 2 other fingers, the R_c gate), obj_lift, nan_reset, tip_dist_pregrasp,
  reward_terms (one [B, K] tensor, column k = term `reward_term_names()[k]`: one TensorDict leaf
  instead of K, under both the root and "next", which the Collector copies every step), and episode summaries
  valid where done: ep_success_once (success at any step), ep_success_end, ep_demo_progress
  (max over the episode), ep_contact_rate (fraction of steps with contact), ep_len, ep_return,
  ep_start_redraws (initial poses drawn again at this episode's reset because the object would have started
  inside the robot; checked for a single CPU sub-env only, else 0; docs/envs.md), ep_start_violations (1 where the
  env's start check counts instead of redrawing, start_check="count", and this episode's object started inside it).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from adadex.envs.spec import EnvSpec

EP_KEYS = ("ep_success_once", "ep_success_end", "ep_demo_progress", "ep_contact_rate", "ep_len", "ep_return",
           "ep_start_redraws", "ep_start_violations")


def _contact_gate(contacts: torch.Tensor, min_other: int = 2) -> torch.Tensor:
    """contacts [B,5] bool (thumb first) -> bool [B]: thumb and >= min_other other fingers touch."""
    contacts = contacts.bool()
    return contacts[:, 0] & (contacts[:, 1:].sum(-1) >= min_other)


class ManiSkillTorchRLEnv(EnvBase):
    """Wrap a ManiSkill env (already built, or a zero-arg factory) as a TorchRL env.

    Args:
        env: a ManiSkill gym env (any wrappers) or a callable returning one.
        horizon: episode length in control steps (None: only the wrapped env's own truncation).
        device: torch device of the sim tensors (cpu for sim_backend=cpu, cuda for physx_cuda).
        torch_threads: if set, `torch.set_num_threads` in the process that builds the env
            (ParallelEnv workers: 1 each, so both CPU cores collect without oversubscription).
    """

    def __init__(
        self,
        env: Any | Callable[[], Any],
        horizon: int | None = None,
        device: str | torch.device = "cpu",
        torch_threads: int | None = None,
        allow_done_after_reset: bool = False,
        stop_at_success: bool = True,
    ) -> None:
        if torch_threads is not None:
            torch.set_num_threads(torch_threads)
        self._env = env() if callable(env) and not hasattr(env, "step") else env
        base = self._env.unwrapped
        self.num_envs = int(getattr(base, "num_envs", 1))
        super().__init__(device=device, batch_size=torch.Size([self.num_envs]))
        self._allow_done_after_reset = allow_done_after_reset
        self.stop_at_success = bool(stop_at_success)
        self.horizon = horizon
        # the test protocol's hold (adadex.rl.evaluate, eval.hold_s): control steps run with the last command after
        # an episode reaches its horizon, ep_success_end then read after them; each hold's (lifted at the horizon,
        # lifted after the hold) [B] pair is appended to hold_log. 0 (training): no hold.
        self.hold_steps = 0
        self.hold_log: list[tuple[torch.Tensor, torch.Tensor]] = []
        act_space = getattr(base, "single_action_space", None) or self._env.action_space
        low = torch.as_tensor(np.asarray(act_space.low), dtype=torch.float32).reshape(-1)
        high = torch.as_tensor(np.asarray(act_space.high), dtype=torch.float32).reshape(-1)
        self.act_dim = low.numel()
        obs, info = self._env.reset()
        obs = self._obs_tensor(obs)
        self.obs_dim = obs.shape[-1]
        # One probe step discovers the info fields (reward terms appear after a reward computation).
        zero = torch.zeros(self.num_envs, self.act_dim, device=self.device)
        _, _, _, _, info = self._env.step(zero)
        self._info_keys = self._select_info_keys(info)
        self._reward_terms = sorted(k for k in info if isinstance(k, str) and k.startswith("reward_terms/")
                                    and isinstance(info[k], torch.Tensor) and info[k].ndim == 1)
        B = self.num_envs
        info_spec = {}
        if self._reward_terms:
            self._info_keys["reward_terms"] = ((len(self._reward_terms),), torch.float32)
        for key, (shape, dtype) in self._info_keys.items():
            info_spec[key] = Unbounded(shape=(B, *shape), dtype=dtype, device=self.device)
        for key in EP_KEYS:
            info_spec[key] = Unbounded(shape=(B, 1), dtype=torch.float32, device=self.device)
        self.observation_spec = Composite(
            observation=Unbounded(shape=(B, self.obs_dim), dtype=torch.float32, device=self.device),
            info=Composite(info_spec, shape=(B,), device=self.device),
            shape=(B,),
            device=self.device,
        )
        self.action_spec = Bounded(
            low=low.expand(B, -1).to(self.device),
            high=high.expand(B, -1).to(self.device),
            shape=(B, self.act_dim),
            dtype=torch.float32,
            device=self.device,
        )
        self.reward_spec = Unbounded(shape=(B, 1), dtype=torch.float32, device=self.device)
        self.done_spec = Composite(
            {k: Categorical(2, shape=(B, 1), dtype=torch.bool, device=self.device)
             for k in ("done", "terminated", "truncated")},
            shape=(B,), device=self.device,
        )
        self._pending_seed: int | None = None
        self._last_obs = obs
        self._init_episode_stats(torch.ones(B, dtype=torch.bool, device=self.device))

    # ------------------------------------------------------------------ helpers
    def _obs_tensor(self, obs: Any) -> torch.Tensor:
        obs = torch.as_tensor(obs, dtype=torch.float32, device=self.device)
        return obs.reshape(self.num_envs, -1)

    def _select_info_keys(self, info: dict) -> dict[str, tuple[tuple[int, ...], torch.dtype]]:
        keys: dict[str, tuple[tuple[int, ...], torch.dtype]] = {}
        for k, v in info.items():
            if not isinstance(v, torch.Tensor) or v.ndim == 0 or v.shape[0] != self.num_envs:
                continue
            if k in ("success", "obj_lift", "demo_progress", "nan_reset", "tip_dist_pregrasp"):
                if v.ndim > 1:
                    continue
                keys[k.replace("/", ".")] = ((1,), torch.float32)
        if "contacts" in info and isinstance(info["contacts"], torch.Tensor):
            keys["contacts"] = ((info["contacts"].shape[-1],), torch.float32)
            keys["contact"] = ((1,), torch.float32)
        keys.setdefault("success", ((1,), torch.float32))
        keys.setdefault("demo_progress", ((1,), torch.float32))
        keys.setdefault("contact", ((1,), torch.float32))
        return keys

    def _info_td(self, info: dict) -> dict[str, torch.Tensor]:
        B = self.num_envs
        out: dict[str, torch.Tensor] = {}
        for key, (shape, _) in self._info_keys.items():
            if key == "contact":
                c = info.get("contacts")
                val = _contact_gate(c).float() if c is not None else torch.zeros(B, device=self.device)
            elif key == "reward_terms":
                zero = torch.zeros(B, device=self.device)  # a term this step did not report (as before packing)
                val = torch.stack([torch.as_tensor(info.get(k, zero), device=self.device).float().reshape(B)
                                   for k in self._reward_terms], -1)
            else:
                val = info.get(key.replace(".", "/"), info.get(key))
                if val is None:
                    val = torch.zeros(B, *shape, device=self.device)
            out[key] = torch.as_tensor(val, device=self.device).float().reshape(B, *shape)
        return out

    def _init_episode_stats(self, mask: torch.Tensor) -> None:
        B = self.num_envs
        if not hasattr(self, "_ep"):
            self._ep = {k: torch.zeros(B, device=self.device) for k in ("succ", "prog", "contact", "len", "ret", "redraws",
                                                                           "violations")}
        for v in self._ep.values():
            v[mask] = 0.0

    # ------------------------------------------------------------------ EnvBase API
    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        mask = None
        if tensordict is not None and "_reset" in tensordict.keys():
            mask = tensordict.get("_reset").reshape(self.num_envs).to(self.device)
        obs = self.reset_tensors(mask)
        out = TensorDict(
            {
                "observation": obs,
                "info": self.observation_spec["info"].zero(),
                "done": torch.zeros(self.num_envs, 1, dtype=torch.bool, device=self.device),
                "terminated": torch.zeros(self.num_envs, 1, dtype=torch.bool, device=self.device),
                "truncated": torch.zeros(self.num_envs, 1, dtype=torch.bool, device=self.device),
            },
            batch_size=self.batch_size,
            device=self.device,
        )
        return out

    def reset_tensors(self, mask: torch.Tensor | None = None, obj_pose: Any = None) -> torch.Tensor:
        """Reset the sub-envs in `mask` (bool [B]; None: all) and return the observation [B, D]: `_reset`'s
        maths without its TensorDict (the lean collector calls it; adadex.rl.lean_collector). `obj_pose` ([7] or
        [B, 7], world pos + quat wxyz; every sub-env) starts the episodes from that object pose instead of a drawn
        one (the grasp env's reset option obj_pose); like any reset it moves ManiSkill's main RNG on, so a caller that
        wants the poses of a test's plain resets draws them first (adadex.deploy.estimated_pose)."""
        src = getattr(self, "_pose_noise_source", None)
        if src is not None and float(src) != self._followed_sigma:
            self._followed_sigma = float(src)
            self.set_pose_noise(self._followed_sigma)
        seed = self._pending_seed
        self._pending_seed = None
        if obj_pose is not None:
            if mask is not None and not bool(mask.all()) and self.num_envs > 1:
                raise ValueError("reset_tensors: obj_pose resets every sub-env (no mask)")
            obs, _ = self._env.reset(seed=seed, options={"obj_pose": torch.as_tensor(obj_pose, dtype=torch.float32)})
            mask = torch.ones(self.num_envs, dtype=torch.bool, device=self.device)
        elif mask is None or bool(mask.all()) or self.num_envs == 1:
            obs, _ = self._env.reset(seed=seed) if seed is not None else self._env.reset()
            mask = torch.ones(self.num_envs, dtype=torch.bool, device=self.device)
        else:
            idx = mask.nonzero().reshape(-1)
            obs, _ = self._env.reset(options={"env_idx": idx})
        obs = self._obs_tensor(obs)
        self._init_episode_stats(mask)
        if self.num_envs == 1:  # the env checks a single CPU sub-env's start (AdaDexGraspEnv.start_redraws)
            self._ep["redraws"][:] = float(getattr(self._env.unwrapped, "start_redraws", 0))
            self._ep["violations"][:] = float(getattr(self._env.unwrapped, "start_violations", 0))
        self._last_obs = obs
        return obs

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        obs, reward, done, terminated, truncated, infos = self.step_tensors(tensordict.get("action"))
        return TensorDict(
            {
                "observation": obs,
                "reward": reward,
                "done": done,
                "terminated": terminated,
                "truncated": truncated,
                "info": TensorDict(infos, batch_size=self.batch_size, device=self.device),
            },
            batch_size=self.batch_size,
            device=self.device,
        )

    def step_tensors(self, action: torch.Tensor) -> tuple[torch.Tensor, ...]:
        """One step: (observation [B, D], reward, done, terminated, truncated (each [B, 1]), info dict of
        [B, ...] tensors): `_step`'s maths without its TensorDicts (the lean collector calls it)."""
        action = action.to(self.device)
        obs, reward, terminated, truncated, info = self._env.step(action)
        B = self.num_envs
        obs = self._obs_tensor(obs)
        reward = torch.as_tensor(reward, device=self.device).float().reshape(B)
        terminated = torch.as_tensor(terminated, device=self.device).bool().reshape(B)
        truncated = torch.as_tensor(truncated, device=self.device).bool().reshape(B)
        infos = self._info_td(info)
        ep = self._ep
        ep["len"] += 1
        ep["ret"] += reward
        ep["succ"] = torch.maximum(ep["succ"], infos["success"].reshape(B))
        ep["prog"] = torch.maximum(ep["prog"], infos["demo_progress"].reshape(B))
        ep["contact"] += infos["contact"].reshape(B)
        if not self.stop_at_success:  # success does not end the episode: only a failed (NaN) state does
            terminated = terminated & ~(infos["success"].reshape(B) > 0.5)
        if self.horizon is not None:
            truncated = truncated | (ep["len"] >= self.horizon)
        truncated = truncated & ~terminated
        done = terminated | truncated
        infos["ep_success_once"] = ep["succ"].clone()
        infos["ep_success_end"] = infos["success"].reshape(B).clone()
        if self.hold_steps and self.horizon is not None and bool((ep["len"] >= self.horizon).any()):
            infos["ep_success_end"] = self._hold(infos["ep_success_end"], terminated)
        infos["ep_demo_progress"] = ep["prog"].clone()
        infos["ep_contact_rate"] = ep["contact"] / ep["len"].clamp(min=1)
        infos["ep_len"] = ep["len"].clone()
        infos["ep_return"] = ep["ret"].clone()
        infos["ep_start_redraws"] = ep["redraws"].clone()
        infos["ep_start_violations"] = ep["violations"].clone()
        for k in EP_KEYS:
            infos[k] = infos[k].reshape(B, 1)
        if not torch.isfinite(obs).all():
            raise FloatingPointError("simulation produced NaN/inf observations")
        self._last_obs = obs
        return obs, reward.reshape(B, 1), done.reshape(B, 1), terminated.reshape(B, 1), truncated.reshape(B, 1), infos

    def _hold(self, at_horizon: torch.Tensor, terminated: torch.Tensor) -> torch.Tensor:
        """The hold after the horizon: the sub-envs' physics runs self.hold_steps control steps on the last
        command; returns lifted after it ([B] float). A scene steps all its sub-envs at once, so every episode must
        reach the horizon together (the test protocol's synchronised rounds); a failed one stays not lifted."""
        reached = self._ep["len"] >= self.horizon
        if not bool((reached | terminated).all()):
            raise RuntimeError(f"hold: sub-envs {(~reached).nonzero().reshape(-1).tolist()[:8]} are not at the horizon "
                               f"{self.horizon} with the others; a hold needs episodes that start together")
        info = self._env.unwrapped.hold_last_command(int(self.hold_steps))
        after = (torch.as_tensor(info["success"], device=self.device).reshape(-1) > 0.5) & ~torch.as_tensor(
            info["fail"], device=self.device).reshape(-1).bool()
        after = (after & ~terminated).float()
        self.hold_log.append((at_horizon.clone(), after.clone()))
        return after

    def _set_seed(self, seed: int | None) -> None:
        self._pending_seed = None if seed is None else int(seed)
        if seed is not None:
            try:
                self._env.action_space.seed(int(seed))
            except Exception:  # noqa: BLE001 - some spaces cannot be seeded; harmless
                pass

    # ------------------------------------------------------------------ project API
    def reward_term_names(self) -> list[str]:
        """Names of the columns of info "reward_terms" (empty when the reward has no terms)."""
        return [k[len("reward_terms/"):] for k in self._reward_terms]

    def follow_pose_noise(self, source: torch.Tensor) -> None:
        """Read the pose-noise factor from `source` (a shared-memory tensor) at every reset; for a
        worker process whose curriculum runs in another process (PPO's async collector)."""
        self._pose_noise_source = source
        self._followed_sigma = None

    def set_pose_noise(self, sigma: float) -> bool:
        """Forward the curriculum noise factor; returns False when the env has no such knob."""
        fn = getattr(self._env.unwrapped, "set_pose_noise", None)
        if fn is None:
            return False
        fn(float(sigma))
        return True

    def close(self, *, raise_if_closed: bool = True) -> None:  # noqa: D401
        try:
            self._env.close()
        finally:
            try:
                super().close(raise_if_closed=raise_if_closed)
            except TypeError:
                super().close()


# ---------------------------------------------------------------------- factories
def _worker_env(torch_threads: int | None, spec: EnvSpec, seed: int | None, device: str) -> ManiSkillTorchRLEnv:
    if torch_threads is not None:
        torch.set_num_threads(torch_threads)
    return ManiSkillTorchRLEnv(spec.make(num_envs=1, seed=seed), horizon=spec.horizon, device=device,
                               stop_at_success=spec.stop_at_success)


def make_torchrl_env(spec: EnvSpec, seed: int | None = None) -> EnvBase:
    """The TorchRL env of `spec`. CPU: `spec.num_envs` single-env ManiSkill sims in a TorchRL ParallelEnv
    (one process and one torch thread each), or in-process when num_envs == 1 / spec.parallel is False
    (SerialEnv for several). GPU: one batched env. Sub-env i is seeded seed + i."""
    import functools

    n = spec.num_envs
    if spec.gpu:
        env = ManiSkillTorchRLEnv(spec.make(seed=seed), horizon=spec.horizon, device="cuda",
                                  stop_at_success=spec.stop_at_success)
    elif n == 1:
        env = ManiSkillTorchRLEnv(spec.make(num_envs=1, seed=seed), horizon=spec.horizon,
                                  stop_at_success=spec.stop_at_success)
    else:
        fns = [functools.partial(_worker_env, None if spec.parallel is False else 1, spec,
                                 None if seed is None else seed + i, "cpu") for i in range(n)]
        if spec.parallel is False:
            from torchrl.envs import SerialEnv

            env = SerialEnv(n, fns)
        else:
            from torchrl.envs import ParallelEnv

            env = ParallelEnv(n, fns, mp_start_method="spawn", num_threads=1)
    if seed is not None:
        env.set_seed(seed)
    return env


def env_factory(cfg: Any, seed: int, env_kwargs: dict | None = None) -> Callable[[], EnvBase]:
    """A picklable zero-argument factory of a composed run config's env (adadex.run_config.env_spec: task,
    sub-envs, sim backend, reward or `sparse_reward`, horizon, control rate, pose-noise range
    curriculum.p_max / theta_max_deg, reference). `env_kwargs` defaults to adadex.run_config.env_kwargs(cfg).
    Picklable so that algo.collector=async can build its worker's env with it."""
    import functools

    from adadex.run_config import env_spec

    return functools.partial(make_torchrl_env, env_spec(cfg, env_kwargs), int(seed))


def reward_term_names(env: EnvBase) -> list[str]:
    """Column names of info "reward_terms", from the adapter or from the first sub-env of a
    SerialEnv / ParallelEnv (which answer a method call with one result per sub-env)."""
    names = env.reward_term_names()
    if names and isinstance(names[0], (list, tuple)):
        names = names[0]
    return list(names)


def set_pose_noise(env: EnvBase, sigma: float) -> None:
    """Curriculum hook on every sub-env, in-process or inside ParallelEnv/SerialEnv workers."""
    env.set_pose_noise(float(sigma))
