"""PPO trainer: torchrl Collector + GAE + ClipPPOLoss, curriculum hook, checkpoints, resume.

Step accounting: frames_per_batch F = rollout_steps * num_envs, iterations = ceil(total_steps / F),
so a run always ends at total_steps = iterations * F, also after any number of resumes.

GAE (TorchRL, pytorch/rl#2462): ClipPPOLoss builds its own default value estimator (gamma=0.99,
lmbda=0.95) when the batch has no "advantage". We call `loss.make_value_estimator(GAE, gamma, lmbda)`
with our values and compute advantages with `loss.value_estimator` before the epochs, so exactly
one estimator with our gamma / lambda is used.

Exact resume (sync collector, CPU sim): every checkpoint is an episode boundary, in the uninterrupted
run as in a resumed one. Right after a checkpoint the collector is rebuilt and every sub-env starts a
new episode from reset seed `boundary_seed(seed, global_step)`; a resumed run does the same after
restoring model, optimiser, normaliser, curriculum, RNG states, step counters and the curve. Episodes do
not depend on what ran before them in an env, so the resumed run continues bit for bit as
the uninterrupted one (tests/test_rl_resume_exact.py). The episodes in flight at a checkpoint are cut
there (their last step is bootstrapped from the critic like any truncation). algo.collector=async is
not exact (docs/performance.md).
"""

from __future__ import annotations

import functools
import random
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
from omegaconf import DictConfig
from torchrl.collectors import AsyncCollector, Collector
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
from torchrl.data.replay_buffers.samplers import SamplerWithoutReplacement
from torchrl.envs import EnvBase
from torchrl.objectives import ClipPPOLoss, ValueEstimators

from adadex import interrupt
from adadex.curriculum import Curriculum
from adadex.rl import lean_collector
from adadex.rl.checkpoint import CKPT_NAME, load_checkpoint, save_checkpoint, set_rng_state
from adadex.rl.policy import FastCollectPolicy, build_policy
from adadex.rl.torchrl_env import reward_term_names
from adadex.run_config import eval_episode_count, step_plan
from adadex.run_logger import RunLogger


class ResumeError(RuntimeError):
    pass


class InjectedFailure(RuntimeError):
    pass


@dataclass
class TrainResult:
    total_steps: int
    iterations: int
    train_wall_s: float
    frames_per_s: float | None
    env_frames_per_s: float | None
    sigma: float
    sigma_full_step: int | None
    curve: list[dict[str, Any]] = field(default_factory=list)
    resumed_from: int | None = None
    warmstart: dict[str, Any] | None = None  # adadex.rl.warmstart.WarmStartResult.as_dict(); its steps are in total_steps
    test_curve: list[dict[str, Any]] = field(default_factory=list)  # eval.at_checkpoints rows (steps not in total_steps)


def boundary_seed(seed: int, global_step: int) -> int:
    """Reset seed of the episodes that start right after a checkpoint at `global_step` (distinct per run
    seed and step; disjoint from the test protocol's seed + 1_000_003 for any budget below ~1e9 steps)."""
    return (10_000_019 * (int(seed) + 1) + int(global_step)) % (2**31 - 1)


# per-update diagnostics copied into each curve row (the update of the row's last batch)
UPDATE_CURVE_KEYS = ("kl_approx", "clip_fraction", "explained_variance", "grad_norm_actor", "grad_norm_critic",
                     "minibatch_steps")

TEST_CURVE_KEYS = ("test_success_rate", "test_held_rate", "test_demo_progress", "test_contact_rate", "test_return",
                   "test_episodes", "test_steps")


def _explained_variance(value: torch.Tensor, target: torch.Tensor) -> float:
    """1 - Var(target - value) / Var(target) of a batch (NaN when the targets do not vary)."""
    var = float(target.float().var()) if target.numel() > 1 else 0.0
    if not var > 0:
        return float("nan")
    return 1.0 - float((target - value).float().var()) / var


def _grad_norm(params: list[torch.Tensor]) -> torch.Tensor:
    grads = [p.grad.detach().reshape(-1) for p in params if p.grad is not None]
    return torch.cat(grads).norm() if grads else torch.zeros(())


def _param_groups(actor, critic) -> tuple[list[torch.Tensor], list[torch.Tensor]]:
    """The actor's and the critic's trainable parameters, the shared observation normaliser in neither
    (it holds buffers only)."""
    actor_params = [p for p in actor.parameters() if p.requires_grad]
    seen = {id(p) for p in actor_params}
    critic_params = [p for p in critic.parameters() if p.requires_grad and id(p) not in seen]
    return actor_params, critic_params


def seed_everything(seed: int) -> None:
    random.seed(seed)
    np.random.seed(seed)
    torch.manual_seed(seed)


def _mean(x: torch.Tensor) -> float:
    return float(x.float().mean()) if x.numel() else float("nan")


def _sigma_following_env(factory: Callable[[], EnvBase], sigma: torch.Tensor) -> EnvBase:
    """The async worker's env: built by `factory`, reading the learner's curriculum sigma from a
    shared-memory tensor at each reset (TorchRL offers no method call on an async collector's env)."""
    torch.set_num_threads(1)
    env = factory()
    env.follow_pose_noise(sigma)
    return env


class PPOTrainer:
    def __init__(self, cfg: DictConfig, env: EnvBase, run_dir: Path, curriculum: Curriculum | None = None,
                 device: str = "cpu", config_hash: str = "", env_factory: Callable[[], EnvBase] | None = None,
                 reference_hash: str | None = None) -> None:
        self.cfg = cfg
        self.env = env
        self.env_factory = env_factory  # algo.collector=async: builds the worker process's own env
        self._async = str(cfg.algo.get("collector", "sync")) == "async"
        self._sigma_shared = torch.zeros(1).share_memory_() if self._async else None  # the worker env reads it
        self.run_dir = Path(run_dir)
        self.device = torch.device(device)
        self.config_hash = config_hash
        self.reference_hash = reference_hash  # recorded in policy_spec: a checkpoint is used only on its reference
        a = cfg.algo
        self.n = int(torch.Size(env.batch_size).numel())  # ParallelEnv of 1-env sims: batch [N, 1]
        plan = step_plan(cfg, self.n)  # the formula adadex.train uses before it builds anything
        self.frames_per_batch, self.iterations, self.total_steps = plan.frames_per_batch, plan.iterations, plan.total_steps
        # the sigma schedule (adadex.algos.ppo.build_trainer passes Curriculum(cfg.curriculum, planned total steps));
        # None: sigma stays 0
        self.curriculum = curriculum
        if curriculum is not None and int(curriculum.total_steps) != self.total_steps:
            raise ValueError(f"the curriculum plans {curriculum.total_steps} steps, this trainer {self.total_steps} "
                             f"({self.n} sub-envs x {cfg.budget.rollout_steps} rollout steps x {self.iterations} iterations)")
        obs_dim = env.observation_spec["observation"].shape[-1]
        self.actor, self.critic, self.norm = build_policy(
            obs_dim, env.action_spec, list(a.actor_hidden), list(a.critic_hidden),
            init_log_std=a.init_log_std, norm_obs=a.norm_obs, device=self.device,
            action_dist=str(a.get("action_dist", "tanh_normal")),
        )
        self.loss = ClipPPOLoss(
            self.actor, self.critic, clip_epsilon=a.clip_epsilon, entropy_bonus=a.entropy_coef > 0,
            entropy_coeff=a.entropy_coef if a.entropy_coef > 0 else None, samples_mc_entropy=a.samples_mc_entropy,
            critic_coeff=a.critic_coef, loss_critic_type="l2", normalize_advantage=a.normalize_advantage,
            clip_value=a.clip_value, functional=False,
        )  # functional=False: same maths, no per-call parameter swapping (to_module) on every forward
        self.loss.make_value_estimator(ValueEstimators.GAE, gamma=a.gamma, lmbda=a.lmbda)
        # foreach: one multi-tensor kernel per Adam op instead of a Python loop over the 16 parameters
        self.optim = torch.optim.Adam(self.loss.parameters(), lr=a.lr, fused=True)
        self.global_step = 0
        self.iteration = 0
        self.curve: list[dict[str, Any]] = []
        self.test_curve: list[dict[str, Any]] = []  # eval.at_checkpoints: one row per checkpoint test
        self.prev_wall = 0.0
        self.resumed_from: int | None = None
        self._pending: dict[str, list[torch.Tensor]] | None = None
        self._reward_term_names: list[str] | None = None  # columns of info "reward_terms", asked once
        self._demos: dict[str, torch.Tensor] | None = None  # the warm start's labelled replays (the BC anchor)
        self.warmstart: dict[str, Any] | None = None
        self.step_offset = 0  # simulated steps before PPO's first batch (the warm start's); curves count them

    # ------------------------------------------------------------------ checkpoints
    @property
    def ckpt_path(self) -> Path:
        return self.run_dir / CKPT_NAME

    def state_dict(self) -> dict[str, Any]:
        return {
            "actor": self.actor.state_dict(), "critic": self.critic.state_dict(), "optim": self.optim.state_dict(),
            "norm": self.norm.state_dict(), "global_step": self.global_step, "iteration": self.iteration,
            "iterations": self.iterations, "frames_per_batch": self.frames_per_batch, "total_steps": self.total_steps,
            "curriculum": self.curriculum.state_dict() if self.curriculum else None, "curve": self.curve,
            "test_curve": self.test_curve,
            "wall_s": self.prev_wall + (time.time() - self._t0 if hasattr(self, "_t0") else 0.0),
            "config_hash": self.config_hash,
            "policy_spec": self.policy_spec(),
            "pending": getattr(self, "_pending", None),  # episode stats not yet in a curve row (log_every > 1)
            "warmstart": self.warmstart,
            "demos": self._demos,
        }

    def policy_spec(self) -> dict[str, Any]:
        """What adadex.rl.inference.load_policy needs to rebuild the actor without an env (extra key,
        ignored by resume; older checkpoints lack it and are read from their tensor shapes)."""
        a, env_cfg = self.cfg.algo, self.cfg.get("env", {})
        spec = self.env.action_spec.space
        return {
            "version": 1, "obs_dim": int(self.env.observation_spec["observation"].shape[-1]),
            "act_dim": int(self.env.action_spec.shape[-1]),
            "actor_hidden": [int(h) for h in a.actor_hidden], "critic_hidden": [int(h) for h in a.critic_hidden],
            "init_log_std": float(a.init_log_std), "norm_obs": bool(a.norm_obs), "norm_clip": float(self.norm.clip),
            "action_dist": str(a.get("action_dist", "tanh_normal")),
            "action_low": spec.low.reshape(-1, spec.low.shape[-1])[0].cpu().tolist(),
            "action_high": spec.high.reshape(-1, spec.high.shape[-1])[0].cpu().tolist(),
            "env": {k: env_cfg.get(k) for k in ("name", "task", "horizon", "control_freq", "observe_reward_state",
                                                "stop_at_success")},
            "reference_hash": self.reference_hash,
        }

    def save(self) -> None:
        save_checkpoint(self.ckpt_path, self.state_dict())

    def maybe_resume(self, mode: str) -> bool:
        mode = str(mode).lower()
        exists = self.ckpt_path.exists()
        if mode == "false" or (mode == "auto" and not exists):
            return False
        if not exists:
            raise ResumeError(f"resume=true but no checkpoint at {self.ckpt_path}")
        try:
            st = load_checkpoint(self.ckpt_path, map_location=self.device)
        except Exception as e:  # noqa: BLE001 - a truncated or foreign file: one line with the way out
            msg = (str(e).splitlines() or [""])[0][:160] or type(e).__name__
            raise ResumeError(f"cannot read checkpoint {self.ckpt_path} ({type(e).__name__}: {msg}); pass resume=false "
                              "to start over") from None
        if not isinstance(st, dict) or "frames_per_batch" not in st:
            raise ResumeError(f"{self.ckpt_path} is not a PPO checkpoint of this suite; pass resume=false to start over")
        if st.get("config_hash") != self.config_hash:
            raise ResumeError(f"checkpoint {self.ckpt_path} was written by a different config (default run dirs are keyed "
                              "by config; this one was set by hand: hydra.run.dir / run_dir); pass resume=false to start over")
        if st["frames_per_batch"] != self.frames_per_batch or st["iterations"] != self.iterations:
            raise ResumeError(f"checkpoint {self.ckpt_path} has a different step plan; pass resume=false to start over")
        # the config names a shipped reference by env, not by content: a file replaced since keeps the run folder
        was = (st.get("policy_spec") or {}).get("reference_hash")
        if was and self.reference_hash and was != self.reference_hash:
            raise ResumeError(f"checkpoint {self.ckpt_path} was trained on reference {was}, the env's is now "
                              f"{self.reference_hash} (its file was replaced): use another runs_dir, or resume=false to start over")
        self.actor.load_state_dict(st["actor"])
        self.critic.load_state_dict(st["critic"])
        self.norm.load_state_dict(st["norm"])
        self.optim.load_state_dict(st["optim"])
        self.global_step, self.iteration = int(st["global_step"]), int(st["iteration"])
        self.curve = list(st["curve"])
        self.test_curve = list(st.get("test_curve") or [])
        self.prev_wall = float(st["wall_s"])
        if self.curriculum is not None and st["curriculum"] is not None:
            self.curriculum.load_state_dict(st["curriculum"])
        set_rng_state(st["rng"])
        self._pending = st.get("pending")
        self.warmstart = st.get("warmstart")
        self._demos = st.get("demos")
        self.step_offset = int(self.warmstart["steps"]) if self.warmstart else 0
        self.resumed_from = self.global_step
        return True

    # ------------------------------------------------------------------ training
    def warm_start(self, env: EnvBase) -> dict[str, Any]:
        """algo.warmstart_episodes > 0: clone the reference's replays in `env` (one in-process sub-env, not
        the collecting env) before the first batch (adadex.rl.warmstart); its steps shift every curve row."""
        from adadex.rl.warmstart import warm_start

        if self.global_step:
            raise RuntimeError("the warm start comes before the first PPO batch (a resumed run already has it)")
        a = self.cfg.algo
        res, data = warm_start(env, self.actor, self.critic, self.norm, episodes=int(a.warmstart_episodes),
                               noise=float(a.warmstart_noise), epochs=int(a.warmstart_epochs), lr=float(a.warmstart_lr),
                               gamma=float(a.gamma), reward_scale=float(a.get("reward_scale", 1.0)),
                               seed=int(self.cfg.seed), sigma=float(a.get("warmstart_sigma", 0.0)))
        self.warmstart = res.as_dict()
        self.step_offset = res.steps
        if float(a.get("warmstart_bc_coef", 0.0)) > 0:
            self._demos = {k: data[k].to(self.device) for k in ("observation", "target")}
        return self.warmstart

    def _update(self, data) -> dict[str, float]:
        """GAE, then `epochs` x `num_minibatches` ClipPPOLoss steps on minibatches drawn without
        replacement from a TensorDictReplayBuffer (SamplerWithoutReplacement: a fresh permutation per
        epoch). The buffer holds only the loss's input keys, which keeps its indexing cheap."""
        a = self.cfg.algo
        scale = float(a.get("reward_scale", 1.0))
        if scale != 1.0:  # the critic and GAE see scaled rewards; the caller's curve read the raw ones already
            data.set(("next", "reward"), data["next", "reward"] * scale)
        with torch.no_grad():
            self.loss.value_estimator(data)
        flat = data.reshape(-1)
        explained_variance = _explained_variance(flat[self.loss.tensor_keys.value].reshape(-1),
                                                 flat[self.loss.tensor_keys.value_target].reshape(-1))
        keys = [k for k in self._loss_keys() if k in flat.keys(include_nested=True)]
        if getattr(self, "_rb", None) is None:
            self._rb = TensorDictReplayBuffer(
                storage=LazyTensorStorage(self.frames_per_batch, device=self.device),
                sampler=SamplerWithoutReplacement(), batch_size=self.frames_per_batch // a.num_minibatches,
            )
        rb = self._rb
        rb.empty()
        rb.extend(flat.select(*keys))
        if a.anneal_lr:
            for g in self.optim.param_groups:
                g["lr"] = a.lr * max(0.0, 1.0 - self.iteration / self.iterations)
        log_keys = ("loss_objective", "loss_critic", "loss_entropy", "entropy", "kl_approx", "clip_fraction")
        sums: dict[str, list[torch.Tensor]] = {}
        actor_params, critic_params = _param_groups(self.actor, self.critic)
        separate = str(a.get("grad_clip", "joint")) == "separate"
        params = list(self.loss.parameters())
        target_kl = a.get("target_kl", None)
        bc_coef = 0.0
        if self._demos is not None:
            from adadex.rl.warmstart import bc_loss

            net = self.actor.module[0].module
            bc_coef = float(a.get("warmstart_bc_coef", 0.0)) * float(a.get("warmstart_bc_decay", 1.0)) ** self.iteration
        steps = 0
        stop = False
        for _ in range(a.epochs):
            if stop:
                break
            for _ in range(a.num_minibatches):
                out = self.loss(rb.sample())
                if target_kl is not None and float(out["kl_approx"].mean()) > float(target_kl):
                    # this minibatch already strays too far from the collecting policy: keep the
                    # update as it is (CleanRL's target_kl check, made before the step)
                    sums.setdefault("kl_approx", []).append(out["kl_approx"].detach().mean())
                    stop = True
                    break
                total = out["loss_objective"] + out["loss_critic"]
                if "loss_entropy" in out.keys():
                    total = total + out["loss_entropy"]
                if bc_coef > 0:  # the DAPG-style anchor on the warm start's replays
                    j = torch.randint(0, len(self._demos["target"]), (self.frames_per_batch // a.num_minibatches,),
                                      device=self.device)
                    lb = bc_loss(net, self._demos["observation"][j], self._demos["target"][j])
                    total = total + bc_coef * lb
                    sums.setdefault("bc_loss", []).append(lb.detach())
                self.optim.zero_grad(set_to_none=True)
                total.backward()
                if separate:  # each network's gradient clipped on its own (norms before clipping logged)
                    gn_actor = torch.nn.utils.clip_grad_norm_(actor_params, a.max_grad_norm)
                    gn_critic = torch.nn.utils.clip_grad_norm_(critic_params, a.max_grad_norm)
                    gn = torch.sqrt(gn_actor ** 2 + gn_critic ** 2)
                else:
                    gn_actor = _grad_norm(actor_params)
                    gn_critic = _grad_norm(critic_params)
                    gn = torch.nn.utils.clip_grad_norm_(params, a.max_grad_norm)
                self.optim.step()
                for k in log_keys:
                    if k in out.keys():
                        sums.setdefault(k, []).append(out[k].detach().mean())
                sums.setdefault("grad_norm", []).append(gn.detach())
                sums.setdefault("grad_norm_actor", []).append(gn_actor.detach())
                sums.setdefault("grad_norm_critic", []).append(gn_critic.detach())
                steps += 1
        self.norm.update(flat["observation"])
        stats = {f"train/{k}": float(torch.stack(v).float().mean()) for k, v in sums.items()}
        stats["train/explained_variance"] = explained_variance
        stats["train/lr"] = self.optim.param_groups[0]["lr"]
        stats["train/minibatch_steps"] = float(steps)
        stats["train/log_std"] = float(self.actor.module[0].module.log_std.detach().mean())
        return stats

    def _loss_keys(self) -> list:
        """The batch keys ClipPPOLoss reads (its in_keys plus the GAE outputs)."""
        tk = self.loss.tensor_keys
        return list(dict.fromkeys([*self.loss.in_keys, tk.advantage, tk.value_target, tk.value]))

    def _checkpoint_test(self, sigma: float, logger: RunLogger | None) -> None:
        """eval.at_checkpoints: the test protocol on the idle training env, at a checkpoint (an episode
        boundary: the episodes after it start from boundary_seed whether or not this ran) with the global
        RNGs put back afterwards (the env's resets draw from them), so training is unchanged. Same seed as the
        final test, so the same initial poses, on the development split always: a final-split test
        (eval.pose_split=final) runs once, at the end."""
        from adadex.rl.checkpoint import rng_state
        from adadex.rl.evaluate import eval_hold_s, evaluate, protocol_seed, stochastic_test

        e, t0 = self.cfg.eval, time.time()
        rngs = rng_state()
        episodes = eval_episode_count(self.cfg, at_checkpoint=True)
        try:
            res = evaluate(self.env, self.actor, episodes, float(e.sigma), deterministic=bool(e.deterministic),
                           seed=protocol_seed(int(self.cfg.seed)), hold_s=eval_hold_s(e, self.env))
            stoch = stochastic_test(self.env, self.actor, e, episodes, protocol_seed(int(self.cfg.seed)))
        finally:
            set_rng_state(rngs)
        if not self._async:
            self.env.set_pose_noise(sigma)  # evaluate set the test's; the collector's env trains at the curriculum's
        step = self.global_step + self.step_offset
        row = {"step": step, **{k: res[k] for k in TEST_CURVE_KEYS}, **stoch}
        row["wall_s"] = round(time.time() - t0, 2)
        self.test_curve.append(row)
        if logger is not None:
            logger.scalars(step, {f"test/{k}": v for k, v in row.items()
                                  if k not in ("step", "wall_s", "test_steps", "stochastic_test_steps")
                                  and isinstance(v, (int, float)) and v == v})

    def _set_sigma(self, sigma: float) -> None:
        """Curriculum noise to the env that collects: in-process, or through shared memory to the
        async worker's env (read at its next reset)."""
        if self._sigma_shared is not None:
            self._sigma_shared.fill_(float(sigma))
        else:
            self.env.set_pose_noise(sigma)

    def _collector(self):
        """Endless collector (we stop after the planned batches; a finished one would close our env).
        sync: TorchRL's Collector on our env; after step 0 (a resume, or the rebuild after a checkpoint)
        its first reset uses boundary_seed, so both runs start the same episodes. async: TorchRL's
        AsyncCollector, with the env built by `env_factory` in a worker process and the weights shared
        through TorchRL's shared-memory sync."""
        policy = FastCollectPolicy(self.actor)
        kw = dict(frames_per_batch=self.frames_per_batch, total_frames=-1, device=self.device, storing_device=self.device)
        if not self._async:
            if self.global_step > 0:
                self.env.set_seed(boundary_seed(int(self.cfg.seed), self.global_step))
            if str(self.cfg.algo.get("collector", "sync")) == "sync" and lean_collector.supports(self.env):
                return lean_collector.LeanCollector(self.env, policy, self.frames_per_batch)
            return Collector(self.env, policy, auto_register_policy_transforms=False, **kw)
        if self.env_factory is None:
            raise ValueError("algo.collector=async needs an env factory (PPOTrainer(env_factory=...); run.py passes one)")
        seed = int(torch.randint(0, 2**31 - 1, (1,)))  # from the seeded global RNG: a seed gives the same worker seed
        collector = AsyncCollector(  # the sigma tensor goes in create_env_kwargs: those are sent with
            # multiprocessing's pickler, which shares torch's shared-memory tensors (cloudpickle, used
            # for create_env_fn, would send a copy)
            functools.partial(_sigma_following_env, self.env_factory), policy,
            create_env_kwargs={"sigma": self._sigma_shared}, num_threads=1, **kw,
        )
        collector.set_seed(seed)
        return collector

    def train(self, logger: RunLogger | None = None) -> TrainResult:
        cfg = self.cfg
        self._t0 = time.time()
        sigma = self.curriculum.sigma if self.curriculum else 0.0
        self._set_sigma(sigma)
        remaining = self.iterations - self.iteration
        collect_s = train_s = 0.0
        frames_done = 0
        if remaining > 0:
            threads = torch.get_num_threads()  # TorchRL's multi-process collectors change and reset them
            collector = self._collector()
            batches = iter(collector)
            restored = self._pending or {}  # a resume's stats not yet in a curve row
            pending: dict[str, list[torch.Tensor]] = {k: list(restored.get(k, []))
                                                      for k in ("succ", "held", "prog", "contact", "ret", "nan")}
            self._pending = pending
            t_last = time.time()
            try:
                while self.iteration < self.iterations:
                    interrupt.check()  # a Ctrl-C whose KeyboardInterrupt landed where it was swallowed
                    data = next(batches)
                    t_col = time.time()
                    collect_s += t_col - t_last
                    self.global_step += self.frames_per_batch
                    self.iteration += 1
                    frames_done += self.frames_per_batch
                    nxt = data["next"]
                    done = nxt["done"].squeeze(-1)
                    info = nxt["info"]
                    succ = info["ep_success_once"].squeeze(-1)[done]
                    pending["succ"].append(succ)
                    pending["held"].append(info["ep_success_end"].squeeze(-1)[done])  # lifted at the episode's end
                    pending["prog"].append(info["ep_demo_progress"].squeeze(-1)[done])
                    pending["contact"].append(info["ep_contact_rate"].squeeze(-1)[done])
                    pending["ret"].append(info["ep_return"].squeeze(-1)[done])
                    reward_terms = {}
                    if "reward_terms" in info.keys():
                        if self._reward_term_names is None:
                            self._reward_term_names = reward_term_names(self.env)
                        means = info["reward_terms"].reshape(-1, len(self._reward_term_names)).float().mean(0)
                        reward_terms = {f"reward/{k}": float(v) for k, v in zip(self._reward_term_names, means)}
                    step_reward = _mean(nxt["reward"])  # raw: _update may scale the batch's rewards (algo.reward_scale)
                    stats = self._update(data)
                    if "nan_reset" in info.keys():
                        nan_resets = float(info["nan_reset"].sum())
                        stats["train/nan_resets"] = nan_resets
                        pending["nan"].append(torch.tensor([nan_resets]))
                    if self.curriculum is not None:
                        sigma = self.curriculum.update(self.global_step, succ > 0.5)
                        self._set_sigma(sigma)
                    if self._async:
                        collector.update_policy_weights_()  # applied in the worker when it reads them, possibly mid-batch
                    t_last = time.time()
                    train_s += t_last - t_col
                    fps = frames_done / max(collect_s + train_s, 1e-9)
                    env_fps = frames_done / max(collect_s, 1e-9)
                    if self.iteration % cfg.budget.log_every == 0 or self.iteration == self.iterations:
                        cat = {k: torch.cat(v) if v else torch.zeros(0) for k, v in pending.items()}
                        row = {
                            "step": self.global_step + self.step_offset,
                            "success_rate": _mean(cat["succ"]), "held_rate": _mean(cat["held"]), "sigma": float(sigma),
                            "demo_progress": _mean(cat["prog"]), "contact_rate": _mean(cat["contact"]),
                            "episode_return": _mean(cat["ret"]), "episodes": int(cat["succ"].numel()),
                            "frames_per_s": fps, "wall_clock_s": self.prev_wall + time.time() - self._t0,
                            "step_reward": step_reward,
                            "nan_resets": int(cat["nan"].sum()),
                            **{k: stats.get(f"train/{k}", float("nan")) for k in UPDATE_CURVE_KEYS},
                        }
                        self.curve.append(row)
                        pending = self._pending = {k: [] for k in pending}
                        if logger is not None:
                            curve_tags = {f"curve/{k}": row[k] for k in ("success_rate", "held_rate", "sigma", "demo_progress",
                                                                          "contact_rate", "episode_return", "step_reward")}
                            logger.scalars(self.global_step + self.step_offset, {**curve_tags, **stats, **reward_terms,
                                                              "train/frames_per_s": fps, "train/env_frames_per_s": env_fps})
                    if logger is not None:
                        logger.progress(self.frames_per_batch, {"sigma": float(sigma), "succ": self.curve[-1]["success_rate"] if self.curve else 0.0,
                                                                "fps": fps})
                    ce = int(cfg.budget.checkpoint_every)
                    saved = self.iteration == self.iterations or \
                        (self.global_step // ce) > ((self.global_step - self.frames_per_batch) // ce)
                    if saved and self.iteration < self.iterations and bool(cfg.eval.get("at_checkpoints", False)):
                        self._checkpoint_test(float(sigma), logger)  # before save: a resume keeps its row
                    if saved:
                        self.save()
                        if logger is not None:
                            last = self.curve[-1] if self.curve else {}
                            shown = {"sigma": float(sigma), "succ": last.get("success_rate", 0.0),
                                     "progress": last.get("demo_progress", 0.0), "fps": fps}
                            test = self.test_curve[-1] if self.test_curve else {}
                            if test.get("step") == self.global_step + self.step_offset:  # this checkpoint's test
                                shown.update({f"test_{k}": test[f"test_{k}_rate"] for k in ("success", "held")
                                              if isinstance(test.get(f"test_{k}_rate"), float)})
                            logger.checkpoint(self.global_step, shown)  # PPO's steps, of its planned total
                    if cfg.fail_at_step is not None and self.global_step >= cfg.fail_at_step:
                        raise InjectedFailure(f"injected failure at step {self.global_step} (fail_at_step)")
                    if saved and not self._async and self.iteration < self.iterations:
                        # the checkpoint is an episode boundary: new episodes from boundary_seed, as a resume does
                        collector.shutdown(close_env=False)
                        collector = self._collector()
                        batches = iter(collector)
                    t_last = time.time()
            finally:
                collector.shutdown(close_env=self._async)
                torch.set_num_threads(threads)
        wall = time.time() - self._t0
        return TrainResult(
            total_steps=self.global_step + self.step_offset, iterations=self.iteration, train_wall_s=self.prev_wall + wall,
            frames_per_s=frames_done / max(collect_s + train_s, 1e-9) if frames_done else None,
            env_frames_per_s=frames_done / max(collect_s, 1e-9) if frames_done else None,
            sigma=float(sigma), sigma_full_step=(self.curriculum.full_step if self.curriculum else None),
            curve=self.curve, resumed_from=self.resumed_from, warmstart=self.warmstart, test_curve=self.test_curve,
        )
