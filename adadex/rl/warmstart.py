"""Warm start from the reference (beyond the paper, off by default): behaviour cloning of the open-loop
replay before PPO.

The paper's policy starts from scratch and finds the reference only through the trajectory-following
reward (80M steps in the paper). A refined reference (adadex.algos.refine) already lifts the object
when its joint commands are replayed at the fixed pose, so the policy can start where the replay ends:

1. `collect_replays`: `episodes` replays of the env's reference in a one-sub-env TorchRL env, the object
   placed with pose noise `sigma` (0: the fixed pose) and the reference moved rigidly with it (the env's
   object-centric reference; at sigma 0 it is the reference itself). Each step executes the replay's
   command plus Gaussian noise of `noise` action bounds and records the noise-free command as the label
   (DART: the labels show how to return to the reference from states the noise led to). Every simulated
   step is counted.
2. `pretrain`: the actor's deterministic action (tanh of its mean, in action-bound units) regresses onto
   the labels; the critic onto the episodes' discounted returns-to-go (rewards times algo.reward_scale,
   as PPO will see them). A fresh Adam, so PPO's optimiser state starts clean.
3. One deterministic test episode of the cloned policy (counted too) says whether cloning worked.

Optionally PPO keeps the cloning loss on these replays as an anchor (algo.warmstart_bc_coef, decayed by
algo.warmstart_bc_decay per iteration): DAPG's demonstration-augmented policy gradient (Rajeswaran et al.
2018), here added to PPO's clipped objective.

Choices (all [ours]): labels clipped to the action bounds; 256-sample minibatches; the log-std stays at
algo.init_log_std.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
import torch
from tensordict import TensorDict
from torchrl.envs import EnvBase
from torchrl.envs.utils import ExplorationType, set_exploration_type, step_mdp


@dataclass
class WarmStartResult:
    episodes: int
    steps: int  # every simulated step: the replays and the test episode
    replay_success: float  # share of the noisy replays that succeeded
    bc_loss: float  # final mean squared action error, in action-bound units
    critic_loss: float
    test_success: bool  # the cloned policy's deterministic episode at the fixed pose
    test_demo_progress: float

    def as_dict(self) -> dict:
        return asdict(self)


def _adapter(env: EnvBase):
    """The ManiSkill env under a one-sub-env ManiSkillTorchRLEnv (the replay reads its drive targets)."""
    inner = getattr(env, "_env", None)
    if inner is None or int(torch.Size(env.batch_size).numel()) != 1:
        raise ValueError("the warm start replays in a one-sub-env, in-process env (ManiSkillTorchRLEnv)")
    return inner.unwrapped


def collect_replays(env: EnvBase, episodes: int, noise: float, seed: int, sigma: float = 0.0) -> tuple[TensorDict, dict]:
    """Noisy replays of `env`'s reference at pose noise `sigma` (module docstring; sigma > 0 needs an
    object-centric env); returns the labelled steps (observation, action = the label, target = the label
    in action-bound units, reward, done) and {"steps", "successes"}."""
    from adadex.envs.agent import pd_lead_steps

    u = _adapter(env)
    if sigma > 0 and not getattr(u, "object_centric", False):
        raise ValueError("warm-start replays at sigma > 0 need the object-centric reference (env kwarg object_centric)")
    horizon = int(u.horizon)
    lead = pd_lead_steps(u.control_freq)
    lo = env.action_spec.space.low.reshape(-1).cpu().numpy()
    hi = env.action_spec.space.high.reshape(-1).cpu().numpy()
    rng = np.random.default_rng(seed)
    env.set_pose_noise(float(sigma))
    env.set_seed(int(seed))
    rows: dict[str, list] = {k: [] for k in ("observation", "action", "reward", "done")}
    steps = successes = 0
    for _ in range(int(episodes)):
        td = env.reset()
        for t in range(horizon):
            # replay_trace's command (the frame `lead` steps ahead minus the drive targets), read from the
            # env's own reference, which the object-centric env has moved with the object
            cmd = (u.reference_targets(offset=lead)[0] - u.agent.actuated_targets()[0]).cpu().numpy()
            label = np.clip(cmd, lo, hi)
            act = np.clip(cmd + noise * hi * rng.standard_normal(cmd.shape), lo, hi) if noise > 0 else label
            td["action"] = torch.as_tensor(act, dtype=torch.float32).reshape(1, -1)
            td = env.step(td)
            steps += 1
            nxt = td["next"]
            done = bool(nxt["done"].reshape(-1)[0])
            rows["observation"].append(td["observation"].reshape(-1).clone())
            rows["action"].append(torch.as_tensor(label, dtype=torch.float32))
            rows["reward"].append(float(nxt["reward"].reshape(-1)[0]))
            rows["done"].append(done or t == horizon - 1)
            if done:
                successes += int(float(nxt["info", "ep_success_once"].reshape(-1)[0]) > 0.5)
                break
            td = step_mdp(td)
    action = torch.stack(rows["action"])
    data = TensorDict({
        "observation": torch.stack(rows["observation"]), "action": action,
        "target": bc_targets(action, torch.as_tensor(lo), torch.as_tensor(hi)),
        "reward": torch.tensor(rows["reward"], dtype=torch.float32), "done": torch.tensor(rows["done"]),
    }, batch_size=[len(rows["reward"])])
    return data, {"steps": steps, "successes": successes}


def returns_to_go(reward: torch.Tensor, done: torch.Tensor, gamma: float) -> torch.Tensor:
    """Discounted return from each step to its episode's end (`done` marks each episode's last step)."""
    out = torch.zeros_like(reward)
    acc = 0.0
    for i in range(len(reward) - 1, -1, -1):
        if bool(done[i]):
            acc = 0.0
        acc = float(reward[i]) + gamma * acc
        out[i] = acc
    return out


def pretrain(actor, critic, norm, data: TensorDict, *, epochs: int, lr: float, gamma: float, reward_scale: float,
             seed: int, batch_size: int = 256) -> tuple[float, float]:
    """Behaviour cloning of the actor's deterministic action and regression of the critic on the
    returns-to-go; returns the last epoch's (action MSE in bound units, critic MSE)."""
    net = actor.module[0].module  # _ActorNet: (loc, scale) from the observation
    obs, target = data["observation"], data["target"]
    norm.update(obs)
    ret = returns_to_go(data["reward"] * reward_scale, data["done"], gamma).unsqueeze(-1)
    params = [*net.mlp.parameters(), *critic.parameters()]
    opt = torch.optim.Adam(params, lr=lr)
    gen = torch.Generator().manual_seed(int(seed))
    n = len(obs)
    bc = vl = float("nan")
    for _ in range(int(epochs)):
        perm = torch.randperm(n, generator=gen)
        bc_sum = vl_sum = 0.0
        for i in range(0, n, batch_size):
            b = perm[i : i + batch_size]
            loss_bc = bc_loss(net, obs[b], target[b])
            loss_v = (critic.module(obs[b]) - ret[b]).pow(2).mean()
            opt.zero_grad(set_to_none=True)
            (loss_bc + loss_v).backward()
            opt.step()
            bc_sum += float(loss_bc.detach()) * len(b)
            vl_sum += float(loss_v.detach()) * len(b)
        bc, vl = bc_sum / n, vl_sum / n
    return bc, vl


def test_episode(env: EnvBase, actor, seed: int) -> tuple[bool, float, int]:
    """One deterministic episode at the fixed pose: (success, demo progress, steps)."""
    env.set_pose_noise(0.0)
    env.set_seed(int(seed))
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        out = env.rollout(int(_adapter(env).horizon), actor, break_when_any_done=True)
    info = out["next", "info"]
    return (bool(float(info["ep_success_once"].reshape(-1)[-1]) > 0.5),
            float(info["ep_demo_progress"].reshape(-1)[-1]), int(out.numel()))


def bc_targets(action: torch.Tensor, low: torch.Tensor, high: torch.Tensor) -> torch.Tensor:
    """Labels in action-bound units ([-1, 1]): what tanh of the actor's mean regresses onto."""
    mid, half = (high + low) / 2, (high - low) / 2
    return ((action - mid) / half).clamp(-1.0, 1.0)


def bc_loss(net, obs: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Mean squared error of the deterministic action in action-bound units against the labels: tanh of the
    TanhNormal mean, or the Normal's mean in normalised units (clipped to the box, as the env clips it)."""
    if getattr(net, "rescale", False):
        return (net.mlp(net.norm(obs)).clamp(-1.0, 1.0) - target).pow(2).mean()
    loc, _ = net(obs)
    return (torch.tanh(loc) - target).pow(2).mean()


def warm_start(env: EnvBase, actor, critic, norm, *, episodes: int, noise: float, epochs: int, lr: float,
               gamma: float, reward_scale: float, seed: int, sigma: float = 0.0) -> tuple[WarmStartResult, TensorDict]:
    """collect_replays -> pretrain -> test_episode (module docstring); also returns the labelled replay
    steps (PPO's optional anchor, algo.warmstart_bc_coef)."""
    data, info = collect_replays(env, episodes, noise, seed, sigma)
    bc, vl = pretrain(actor, critic, norm, data, epochs=epochs, lr=lr, gamma=gamma, reward_scale=reward_scale, seed=seed)
    ok, prog, test_steps = test_episode(env, actor, seed + 1)
    return WarmStartResult(episodes=int(episodes), steps=info["steps"] + test_steps,
                           replay_success=info["successes"] / max(int(episodes), 1), bc_loss=bc, critic_loss=vl,
                           test_success=ok, test_demo_progress=prog), data
