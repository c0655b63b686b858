"""A pose-conditioned edit policy (beyond the paper): one reference edit per episode, chosen from the
object's initial pose, trained with PPO on a one-step MDP (the DemoGrasp idea, arXiv 2509.22149, on this
suite's references).

An episode is one decision. `EditDecisionEnv` (a TorchRL env) resets the simulator, observes the object's
initial pose relative to the reference's (dx / P_max, dy / P_max, yaw / Theta_max; an estimate of it by default,
the true pose + pose_estimate_noise's Gaussian error, as a robot's pose estimator gives), takes an action in
[-1, 1]^5 (or ^6 with grasp_yaw), maps it to a `ReferenceEdit` (init + action * half, `edit_box`), moves the edited
reference with the object (`edit_and_move`, one arm IK), replays it open loop and ends. Its reward: 1 on success,
else the CEM search's lift credit (lift_credit * max_lift / success_lift once the object rose lift_floor), minus
a table-collision penalty (collision_coef * min(depth / collision_depth, 1), depth = how far the planned
fingertips or hand base go below the table top). Every simulated control step of every training episode is
counted toward budget.total_steps; the held-out tests (deterministic policy, every test_every iterations) and
the final test are measurements and are not counted (they select nothing: the last policy is tested).

PPO: TorchRL's Collector gathers decisions_per_batch decisions, ClipPPOLoss on the same TanhNormal actor /
critic as the paper's method (adadex.rl.policy). With one step per episode the advantage is reward - V(s) and
the value target is the reward (GAE with done = True gives exactly these; they are set directly). The run
checkpoints after every iteration (atomically) and resumes bit for bit.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from omegaconf import DictConfig, OmegaConf
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded, Composite, Unbounded
from torchrl.envs import EnvBase
from torchrl.envs.utils import ExplorationType, set_exploration_type

from adadex.algos import Job, Outcome, register
from adadex.algos.episode_score import lift_score
from adadex.config import EditPolicyConf
from adadex.geometry import pose_estimate_error
from adadex.rl.checkpoint import load_checkpoint, rng_state, save_checkpoint, set_rng_state
from adadex.run_config import curriculum_config, env_spec, eval_episode_count, eval_hold_steps, eval_pose_split
from adadex.run_config import env_kwargs as config_env_kwargs  # the run functions take an env_kwargs argument

TABLE_TOP_Z = 0.0  # m: ManiSkill's TableSceneBuilder puts the table top at z = 0
CKPT_NAME = "edit_policy.pt"
OBS_DIM = 3  # dx / P_max, dy / P_max, yaw / Theta_max
ESTIMATE_STREAM = 0x9E57  # the pose estimate's error stream: numpy's rng of [the episode's reset seed, this]


def train_seed(seed: int) -> int:
    """Reset seed of training decision 0 (decision k uses train_seed + k; the edit search's training base)."""
    return 1_000_000 * (int(seed) + 1)


def table_depth(ref) -> float:
    """How far (m) the reference's fingertips or hand base go below the table top at their lowest (0 if never)."""
    from adadex.geometry import quat_to_matrix_np

    R = quat_to_matrix_np(np.asarray(ref.object_pose[:, 3:], dtype=np.float64))  # [T, 3, 3]
    tips = np.einsum("tij,tkj->tki", R, ref.fingertip_rel_obj[:, :, :3]) + ref.object_pose[:, None, :3]
    low = min(float(tips[..., 2].min()), float(ref.hand_base_pose[:, 2].min()))
    return max(0.0, TABLE_TOP_Z - low)


def policy_conf(cfg: DictConfig) -> EditPolicyConf:
    """The run config's edit_policy group as an EditPolicyConf."""
    return EditPolicyConf(**OmegaConf.to_container(cfg.edit_policy, resolve=True))


def wide_spec(spec, scale: float):
    """`spec` with its initial-pose range (position and yaw) scaled by `scale` (the wider-range test)."""
    return spec.replace(pos_noise_max=spec.pos_noise_max * scale, yaw_noise_max_deg=spec.yaw_noise_max_deg * scale)


def edit_box(conf: EditPolicyConf) -> tuple[np.ndarray, np.ndarray]:
    """(init, half) of the action -> edit map: the five EDIT_PARAMS' box, then grasp_yaw's when its range is > 0."""
    init, half = list(conf.init_mean), list(conf.half_range)
    if conf.grasp_yaw_range > 0:
        init, half = init + [0.0], half + [float(conf.grasp_yaw_range)]
    return np.asarray(init, dtype=np.float64), np.asarray(half, dtype=np.float64)


def edit_rule_of(actor, init, half, p_max: float, yaw_max: float, ramp: int, reference_hash: str, train_steps: int,
                 first_success_step: int | None):
    """The actor's deterministic policy (tanh of its MLP's mean) as an EditRule."""
    from torch import nn

    from adadex.retarget.edit import EditRule

    ws = []
    for m in actor.module[0].module.mlp.modules():
        if isinstance(m, nn.Linear):
            ws += [m.weight.detach().double().numpy().copy(), m.bias.detach().double().numpy().copy()]
    return EditRule(tuple(ws), np.array(init, dtype=np.float64), np.array(half, dtype=np.float64), float(p_max),
                    float(yaw_max), int(ramp), str(reference_hash), int(train_steps), first_success_step)


class EditDecisionEnv(EnvBase):
    """One decision per episode (see the module docstring). `sim`: a one-sub-env CPU AdaDex env with the
    sparse success reward (adadex.algos.edit_search.search_env); `reference`: the base reference.
    Reset seeds are `seed0 + k` for the k-th reset (`next_index`). `feature_range`: (P_max, Theta_max) the
    features are scaled by (default the sim's own range)."""

    def __init__(self, sim, reference, conf: EditPolicyConf, horizon: int, seed0: int, lead: int | None = None,
                 feature_range: tuple[float, float] | None = None):
        super().__init__(batch_size=torch.Size([]))
        self.sim, self.reference, self.conf = sim, reference, conf
        self.horizon, self.seed0, self.lead, self.next_index = int(horizon), int(seed0), lead, 0
        u = sim.unwrapped
        # features are offsets in units of the training range (P_max m, Theta_max rad); a wider test keeps them
        self.p_max, self.yaw_max = feature_range or (float(u.pos_noise_max), float(u.yaw_noise_max))
        self.success_lift = float(u.success_lift)
        self.init, self.half = edit_box(conf)
        self.observation_spec = Composite(
            observation=Unbounded((OBS_DIM,), dtype=torch.float32),
            success=Unbounded((1,), dtype=torch.float32),
            max_lift=Unbounded((1,), dtype=torch.float32),
            sim_steps=Unbounded((1,), dtype=torch.int64),
            table_depth=Unbounded((1,), dtype=torch.float32),
        )
        self.action_spec = Bounded(-1.0, 1.0, (len(self.half),), dtype=torch.float32)
        self.reward_spec = Unbounded((1,), dtype=torch.float32)
        self._shift: tuple[np.ndarray, float] = (np.zeros(2), 0.0)  # the pose estimate's offset: what the policy reads
        self.true_shift: tuple[np.ndarray, float] = (np.zeros(2), 0.0)  # the simulator's
        mm, deg = (float(v) for v in conf.pose_estimate_noise)
        self.estimate_noise = (mm / 1000.0, float(np.radians(deg)))  # std (m per horizontal axis, rad of yaw)
        self._obs = torch.zeros(OBS_DIM)
        self.sigma = 0.0  # pose noise of the next resets
        self.reset_sigma = 0.0  # the noise the last reset used (a checkpoint keeps it: see `first_reset_sigma`)
        self.first_reset_sigma: float | None = None  # used once by the next reset (a resumed run's pending episode)

    def set_pose_noise(self, sigma: float) -> None:
        self.sigma = float(sigma)

    def edit_of(self, action) -> Any:
        """The ReferenceEdit of an action in [-1, 1]^5."""
        from adadex.retarget.edit import edit_from_action

        return edit_from_action(action, self.init, self.half, self.conf.ramp)

    def _zeros(self) -> dict[str, torch.Tensor]:
        return {"success": torch.zeros(1), "max_lift": torch.zeros(1), "sim_steps": torch.zeros(1, dtype=torch.int64),
                "table_depth": torch.zeros(1)}

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        from adadex.retarget.edit import object_shift

        sigma = self.sigma if self.first_reset_sigma is None else self.first_reset_sigma
        self.first_reset_sigma = None
        self.sim.unwrapped.set_pose_noise(sigma)
        reset_seed = self.seed0 + self.next_index
        self.sim.reset(seed=reset_seed)
        self.next_index += 1
        self.reset_sigma = sigma
        pose = self.sim.unwrapped.obj_init_pose[0].cpu().numpy().astype(np.float64)
        dxy, yaw = object_shift(self.reference, pose)
        self.true_shift = (dxy, yaw)
        pos_std, yaw_std = self.estimate_noise
        if pos_std > 0 or yaw_std > 0:  # the estimate's error, a function of the episode's seed alone
            e_xy, e_yaw = pose_estimate_error([reset_seed, ESTIMATE_STREAM], pos_std, yaw_std)
            dxy, yaw = dxy + e_xy, float(yaw + e_yaw)
        self._shift = (dxy, yaw)
        self._obs = torch.tensor([dxy[0] / self.p_max, dxy[1] / self.p_max, yaw / self.yaw_max], dtype=torch.float32)
        return TensorDict({"observation": self._obs.clone(), **self._zeros(), "done": torch.zeros(1, dtype=torch.bool),
                           "terminated": torch.zeros(1, dtype=torch.bool)}, batch_size=[])

    def decide(self, action, full_horizon: bool = False, hold_steps: int = 0) -> tuple[float, bool, float, int, float, bool | None]:
        """Apply `action` to the episode just reset: (reward, success, max lift, simulated steps, table depth,
        held). `full_horizon` (tests): the replay runs on past its success to the horizon and `held` says whether
        the object is still up at the last step, or after `hold_steps` more of the last command (None otherwise);
        the held at the horizon is kept in self.last_held_at_horizon."""
        from adadex.envs.replay import replay_reference
        from adadex.retarget.edit import edit_and_move

        dxy, yaw = self._shift
        ref = edit_and_move(self.reference, self.edit_of(action), dxy, yaw)
        res = replay_reference(self.sim, ref, self.horizon, lead=self.lead, full_horizon=full_horizon,
                               hold_steps=hold_steps if full_horizon else 0)
        steps = int(self.sim.unwrapped.elapsed_steps.reshape(-1)[0])
        if full_horizon and hold_steps and steps >= self.horizon:
            steps += int(hold_steps)  # the hold's steps (the env's step counter does not move in them)
        self.last_held_at_horizon = res.held_at_horizon
        depth = table_depth(ref)
        c = self.conf
        reward = lift_score(bool(res.success), res.max_lift, self.success_lift, c.lift_credit, c.lift_floor)
        reward -= c.collision_coef * min(depth / c.collision_depth, 1.0) if c.collision_depth > 0 else 0.0
        return reward, bool(res.success), float(res.max_lift), steps, depth, res.held

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        reward, success, lift, steps, depth, _ = self.decide(tensordict.get("action"))
        done = torch.ones(1, dtype=torch.bool)
        return TensorDict({"observation": self._obs.clone(), "reward": torch.tensor([reward], dtype=torch.float32),
                           "success": torch.tensor([float(success)]), "max_lift": torch.tensor([lift]),
                           "sim_steps": torch.tensor([steps], dtype=torch.int64), "table_depth": torch.tensor([depth]),
                           "done": done, "terminated": done.clone()}, batch_size=[])

    def _set_seed(self, seed: int | None) -> None:
        if seed is not None:
            self.seed0 = int(seed)


@dataclass
class PolicyTest:
    success_rate: float
    max_lift: float
    episodes: int
    steps: int
    held_rate: float | None = None  # full_horizon tests: still lifted at the horizon's last step (or after the hold)
    held_at_horizon_rate: float | None = None  # with a hold: at the horizon's last step, before it
    held_episodes: list[int] | None = None  # full_horizon tests: each episode's held (1 / 0), in test order
    success_episodes: list[int] | None = None  # each episode's lifted at some step (1 / 0), in test order


def evaluate_policy(env: EditDecisionEnv, actor, episodes: int, sigma: float, seed0: int,
                    full_horizon: bool = False, hold_steps: int = 0, exact: bool = False) -> PolicyTest:
    """The deterministic policy on `episodes` fresh poses (reset seeds seed0 + i) at `sigma` (an env kept for
    tests: its noise stays at `sigma`; its seeds are restored afterwards). `actor`: the TorchRL actor or an
    EditRule (its numpy copy, as exported). `full_horizon`: each replay runs on past its success to the horizon
    and the held rate is measured (the final tests), after `hold_steps` control steps of the last command where
    > 0 (eval.hold_s); success and max lift are as without it, steps grow. `exact`: the policy reads the
    simulator's pose, not the estimate (edit_policy.pose_estimate_noise off for this test)."""
    from adadex.retarget.edit import EditRule

    if isinstance(actor, EditRule):
        rule = actor

        def actor(td):  # noqa: F811  (the rule on the features the env observed)
            dxy, yaw = env._shift
            return {"action": torch.as_tensor(rule.action(dxy, yaw), dtype=torch.float32)}

    keep = (env.seed0, env.next_index, env.estimate_noise)
    env.seed0, env.next_index = int(seed0), 0
    if exact:
        env.estimate_noise = (0.0, 0.0)
    env.set_pose_noise(sigma)
    succ, lifts, held, at_horizon, steps = [], [], [], [], 0
    try:
        with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
            for _ in range(int(episodes)):
                td = actor(env.reset())
                _, s, lift, n, _, h = env.decide(td["action"], full_horizon=full_horizon, hold_steps=hold_steps)
                succ.append(s)
                lifts.append(lift)
                held.append(h)
                at_horizon.append(env.last_held_at_horizon)
                steps += n
    finally:
        env.seed0, env.next_index, env.estimate_noise = keep
    return PolicyTest(float(np.mean(succ)) if succ else float("nan"), float(np.mean(lifts)) if lifts else float("nan"),
                      len(succ), steps, float(np.mean(held)) if full_horizon and held else None,
                      float(np.mean(at_horizon)) if full_horizon and hold_steps and at_horizon else None,
                      [int(bool(h)) for h in held] if full_horizon else None, [int(bool(x)) for x in succ])


class EditPolicyTrainer:
    """PPO on EditDecisionEnv with the curriculum's sigma; `run(logger)` trains to budget.total_steps."""

    def __init__(self, cfg: DictConfig, env: EditDecisionEnv, test_env: EditDecisionEnv, run_dir: Path,
                 config_hash: str | None = None):
        from torchrl.objectives import ClipPPOLoss

        from adadex.curriculum import Curriculum
        from adadex.rl.policy import build_policy

        self.cfg, self.env, self.test_env, self.run_dir = cfg, env, test_env, Path(run_dir)
        self.conf = policy_conf(cfg)
        self.total = int(cfg.budget.total_steps)
        self.seed = int(cfg.seed)
        self.actor, self.critic, _ = build_policy(OBS_DIM, env.action_spec, list(self.conf.hidden), list(self.conf.hidden),
                                                  init_log_std=self.conf.init_log_std, norm_obs=False)
        self.loss = ClipPPOLoss(self.actor, self.critic, clip_epsilon=self.conf.clip_epsilon, entropy_bonus=False,
                                critic_coeff=1.0, loss_critic_type="l2", normalize_advantage=True)
        self.optim = torch.optim.Adam(self.loss.parameters(), lr=self.conf.lr)
        self.curriculum = Curriculum(curriculum_config(cfg), self.total)
        self.step, self.iteration, self.first_success_step = 0, 0, None
        self.rows: list[dict] = []
        self.config_hash = config_hash
        self.resumed_from: int | None = None
        self.train_wall = 0.0

    # ---- state ------------------------------------------------------------------------------
    @property
    def ckpt(self) -> Path:
        return self.run_dir / CKPT_NAME

    def _save(self) -> None:
        save_checkpoint(self.ckpt, {
            "actor": self.actor.state_dict(), "critic": self.critic.state_dict(), "optim": self.optim.state_dict(),
            "step": self.step, "iteration": self.iteration, "first_success_step": self.first_success_step,
            "rows": self.rows, "curriculum": self.curriculum.state_dict(), "next_index": self.env.next_index,
            "reset_sigma": self.env.reset_sigma,
            "rng": rng_state(), "config_hash": self.config_hash, "train_wall": self.train_wall,
            "reference_hash": self.env.reference.content_hash()})

    def maybe_resume(self, resume: str = "auto") -> None:
        resume = str(resume).lower()
        if resume == "false" or not self.ckpt.exists():
            if resume == "true":
                raise RuntimeError(f"resume=true but no checkpoint at {self.ckpt}")
            return
        st = load_checkpoint(self.ckpt)
        if st.get("config_hash") != self.config_hash:
            raise RuntimeError(f"checkpoint {self.ckpt} was written by a different config; pass resume=false to start over")
        # the config names the reference by env, not by content: a shipped file replaced since would be resumed on
        ref_now = self.env.reference.content_hash()
        if st.get("reference_hash", ref_now) != ref_now:
            raise RuntimeError(f"checkpoint {self.ckpt} was trained on reference {st['reference_hash']}, the env's is now "
                               f"{ref_now} (its file was replaced): use another runs_dir, or resume=false to start over")
        self.actor.load_state_dict(st["actor"])
        self.critic.load_state_dict(st["critic"])
        self.optim.load_state_dict(st["optim"])
        self.step, self.iteration, self.first_success_step = int(st["step"]), int(st["iteration"]), st["first_success_step"]
        self.rows, self.train_wall = list(st["rows"]), float(st.get("train_wall", 0.0))
        self.curriculum.load_state_dict(st["curriculum"])
        # the collector's first reset redoes the episode the checkpointed run had reset but not decided yet
        self.env.next_index = int(sum(r["episodes"] for r in self.rows))
        self.env.first_reset_sigma = float(st["reset_sigma"])
        set_rng_state(st["rng"])
        self.resumed_from = self.step

    # ---- training ---------------------------------------------------------------------------
    def _update(self, data: TensorDictBase) -> dict[str, float]:
        c = self.conf
        with torch.no_grad():
            self.critic(data)
        reward = data["next", "reward"]
        data.set("advantage", reward - data["state_value"])
        data.set("value_target", reward)
        n = data.shape[0]
        losses = []
        for _ in range(c.epochs):
            perm = torch.randperm(n)
            for i in range(0, n, c.minibatch_size):
                mb = data[perm[i:i + c.minibatch_size]]
                out = self.loss(mb)
                loss = out["loss_objective"] + out["loss_critic"]
                self.optim.zero_grad()
                loss.backward()
                torch.nn.utils.clip_grad_norm_(self.loss.parameters(), 1.0)
                self.optim.step()
                losses.append(float(loss.detach()))
        return {"loss": float(np.mean(losses)) if losses else float("nan")}

    def _heldout(self) -> PolicyTest:
        from adadex.algos.edit_search import heldout_seed

        return evaluate_policy(self.test_env, self.actor, self.conf.test_episodes, float(self.cfg.eval.sigma),
                           heldout_seed(self.seed))

    def edit_rule(self):
        """The deterministic policy as an EditRule (numpy; the artifact a skill or an env applies)."""
        return edit_rule_of(self.actor, self.env.init, self.env.half, self.env.p_max, self.env.yaw_max, self.conf.ramp,
                            self.env.reference.content_hash(), self.step, self.first_success_step)

    def mean_edit(self) -> dict[str, float]:
        """The deterministic policy's edit at the reference's own pose (zero features)."""
        with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
            td = self.actor(TensorDict({"observation": torch.zeros(OBS_DIM)}, batch_size=[]))
        return self.env.edit_of(td["action"]).as_dict()

    def run(self, logger=None) -> None:
        from torchrl.collectors import Collector

        from adadex.retarget.edit import edit_fields

        c = self.conf
        logged = edit_fields(len(self.env.half))  # the edit's varied fields, logged per iteration
        self.env.set_pose_noise(self.curriculum.sigma)
        collector = Collector(self.env, self.actor, frames_per_batch=c.decisions_per_batch, total_frames=-1,
                              auto_register_policy_transforms=False)
        try:
            it = iter(collector)
            while self.step < self.total:
                t0 = time.time()
                sigma = self.curriculum.sigma
                data = next(it)
                nxt = data["next"]
                succ = nxt["success"].reshape(-1).numpy() > 0.5
                steps = nxt["sim_steps"].reshape(-1).numpy()
                for s, n in zip(succ, steps):
                    self.step += int(n)
                    if s and self.first_success_step is None:
                        self.first_success_step = self.step
                stats = self._update(data.reshape(-1))
                self.iteration += 1
                self.curriculum.update(self.step, succ.tolist())
                self.env.set_pose_noise(self.curriculum.sigma)  # read at the next reset
                row = {"step": self.step, "success_rate": float(succ.mean()), "sigma": sigma, "demo_progress": "",
                       "contact_rate": "", "episode_return": float(nxt["reward"].mean()), "episodes": int(len(succ)),
                       "iteration": self.iteration, "table_depth_max": float(nxt["table_depth"].max()),
                       "log_std": float(self.actor.module[0].module.log_std.detach().mean()), **stats,
                       **{f"edit_{k}": v for k, v in self.mean_edit().items() if k in logged}}
                if self.iteration % c.test_every == 0 or self.step >= self.total:
                    h = self._heldout()
                    row.update(test_success_rate=h.success_rate, test_max_lift=h.max_lift, test_episodes=h.episodes,
                               test_steps=h.steps)
                wall = time.time() - t0
                self.train_wall += wall
                row["frames_per_s"] = float(steps.sum()) / max(wall, 1e-9)
                row["wall_clock_s"] = self.train_wall
                self.rows.append(row)
                self._save()
                if self.cfg.fail_at_step is not None and self.step >= self.cfg.fail_at_step:  # testing hook
                    from adadex.rl.ppo import InjectedFailure

                    raise InjectedFailure(f"injected failure at step {self.step} (fail_at_step)")
                if logger is not None:
                    logger.scalars(self.step, {f"edit_policy/{k}": v for k, v in row.items() if isinstance(v, (int, float))})
                    logger.progress(int(steps.sum()), {"success": row["success_rate"], "sigma": sigma,
                                                       **({"test": row["test_success_rate"]} if "test_success_rate" in row else {})})
        finally:
            collector.shutdown(close_env=False)


def run_edit_policy(cfg: DictConfig, run_dir: Path, env_kwargs: dict | None = None,
                    config_hash: str | None = None) -> tuple[dict, list[dict], Any]:
    """The `algo=edit_policy` job of run.py: train, then the test protocol (eval.sigma, the edit search's final
    test seeds) and the wider-range test. Returns (metrics without the run.py base keys, curve rows, the
    trained EditRule: the artifact beside metrics.json)."""
    from adadex.algos.edit_search import final_test_seed, replay_lead_of, search_env, steps_to
    from adadex.run_logger import RunLogger

    conf = policy_conf(cfg)
    spec = env_spec(cfg, env_kwargs)
    seed, horizon = int(cfg.seed), int(cfg.env.horizon)
    lead = replay_lead_of(conf, int(cfg.env.control_freq))
    split = eval_pose_split(cfg)
    test_seed = final_test_seed(seed, split)
    sim, test_sim = search_env(spec, seed), search_env(spec, seed)
    ref = sim.unwrapped.reference
    try:
        env = EditDecisionEnv(sim, ref, conf, horizon, train_seed(seed), lead)
        test_env = EditDecisionEnv(test_sim, ref, conf, horizon, test_seed, lead)
        torch.manual_seed(seed)
        np.random.seed(seed)
        run_dir.mkdir(parents=True, exist_ok=True)
        tr = EditPolicyTrainer(cfg, env, test_env, run_dir, config_hash)
        tr.maybe_resume(cfg.resume)
        logger = RunLogger(run_dir / "tb", tensorboard=cfg.logger.tensorboard, progress_bar=cfg.logger.progress_bar,
                           total=tr.total, initial=tr.step, desc=f"{cfg.exp_name}/{cfg.env.name}/seed_{seed}")
        try:
            tr.run(logger)
        finally:
            logger.close()
        t1 = time.time()
        sigma = float(cfg.eval.sigma)
        redraws0, violations0 = test_sim.unwrapped.start_redraws_total, test_sim.unwrapped.start_violations_total
        hold = eval_hold_steps(cfg)
        test = evaluate_policy(test_env, tr.actor, eval_episode_count(cfg), sigma, test_seed, full_horizon=True,
                               hold_steps=hold)
        test_redraws = test_sim.unwrapped.start_redraws_total - redraws0  # initial poses drawn again (docs/envs.md)
        test_violations = test_sim.unwrapped.start_violations_total - violations0  # start_check "count": kept, counted
        exact = {}
        if any(float(v) > 0 for v in conf.pose_estimate_noise):  # the same poses, the simulator's pose read
            e = evaluate_policy(test_env, tr.actor, eval_episode_count(cfg), sigma, test_seed,
                                full_horizon=True, hold_steps=hold, exact=True)
            exact = {"test_exact_success_rate": e.success_rate, "test_exact_held_rate": e.held_rate,
                     "test_exact_steps": e.steps}
        wide: dict[str, Any] = {}
        if conf.wide_test_scale > 0:
            s = conf.wide_test_scale
            wspec = wide_spec(spec, s)
            wsim = search_env(wspec, seed)
            try:
                wenv = EditDecisionEnv(wsim, ref, conf, horizon, test_seed, lead, (env.p_max, env.yaw_max))
                w = evaluate_policy(wenv, tr.actor, eval_episode_count(cfg), sigma, test_seed, full_horizon=True,
                                    hold_steps=hold)
                wide_redraws = wsim.unwrapped.start_redraws_total
            finally:
                wsim.close()
            wide = {"test_wide_success_rate": w.success_rate, "test_wide_held_rate": w.held_rate, "test_wide_max_lift": w.max_lift,
                    "test_wide_episodes": w.episodes, "test_wide_scale": s, "test_wide_start_redraws": int(wide_redraws),
                    "test_wide_pos_noise_max": wspec.pos_noise_max, "test_wide_yaw_noise_max_deg": wspec.yaw_noise_max_deg}
        eval_s = time.time() - t1
        rows = tr.rows
        metrics = {
            "status": "ok", "total_steps": tr.step, "train_steps": tr.step, "decisions": int(sum(r["episodes"] for r in rows)),
            "test_success_rate": test.success_rate, "test_held_rate": test.held_rate, "test_max_lift": test.max_lift,
            "test_held_at_horizon_rate": test.held_at_horizon_rate, "test_hold_s": hold / int(cfg.env.control_freq),
            "test_episodes": test.episodes,
            "test_sigma": sigma, "test_cases": 1 if sigma == 0.0 else test.episodes, "test_steps": test.steps,
            "test_start_redraws": int(test_redraws), "test_start_violations": int(test_violations), **wide, **exact,
            "test_pose_estimate_noise": [float(v) for v in conf.pose_estimate_noise], "test_pose_split": split,
            "test_held_episodes": test.held_episodes, "test_success_episodes": test.success_episodes,
            "success_at_end": rows[-1]["success_rate"] if rows else None,
            "wall_clock_s": tr.train_wall + eval_s, "train_wall_s": tr.train_wall, "eval_wall_s": eval_s,
            "frames_per_s": tr.step / max(tr.train_wall, 1e-9), "final_sigma": tr.curriculum.sigma,
            "sigma_full_step": tr.curriculum.full_step, "iterations": tr.iteration, "resumed_from": tr.resumed_from,
            "num_envs": 1, "sim_backend": "cpu", "reward_kind": "binary_success", "curriculum_mode": cfg.curriculum.mode,
            "eval_sigma": sigma, "run_dir": str(run_dir), "algo": "edit_policy", "first_success_step": tr.first_success_step,
            "steps_to_test_80": steps_to(rows, "test_success_rate", 0.8), "edit_at_reference_pose": tr.mean_edit(),
            "object_centric": True, "horizon": horizon, "control_freq": int(cfg.env.control_freq), "replay_lead": lead,
            "heldout_steps": int(sum(r.get("test_steps", 0) for r in rows)), "heldout_steps_counted": False,
        }
        rule = tr.edit_rule()
        metrics["edit_rule_reference_hash"] = rule.reference_hash
        return metrics, rows, rule
    finally:
        sim.close()
        test_sim.close()


@register("edit_policy")
def edit_policy_job(job: Job) -> Outcome:
    """algo=edit_policy (beyond the paper): PPO on a one-step MDP whose action is a reference edit,
    conditioned on the object's initial pose (adadex.algos.edit_policy; settings in the `edit_policy` node)."""
    from adadex.retarget.edit import EDIT_RULE_NAME

    found, rows, rule = run_edit_policy(job.cfg, job.run_dir, env_kwargs=config_env_kwargs(job.cfg), config_hash=job.base["config_hash"])
    return Outcome(found, rows, None, f"steps={found['total_steps']} first_success={found['first_success_step']} "
                                      f"test={found['test_success_rate']:.2f}", artifacts={EDIT_RULE_NAME: rule})
