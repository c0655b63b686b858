"""Selection protocol (paper Tables III-IV): bleach, skills S1..S3, tasks T1..T5, N trials each.

Per trial: build the scene (standing -> bleach_bottom's env pose distribution, lying -> bleach_lying's,
at full curriculum noise sigma = 1), read the object pose, render an image where rendering works,
select a skill, execute it in that skill's env with the object set to the trial's pose, record success.

Task success (project definition, docs/skills.md) = the executed skill lifted the object (>= 0.20 m
above its start at the end of the episode) AND the selected skill is in the task's accepted set:
  T1, T4 (no preference): any skill;  T2 (standing, bottom): bleach_bottom;
  T3 (standing, top -> highest feasible grasp): bleach_upper_middle;
  T5 (lying, bottom: impossible, feasibility wins): bleach_lying.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from adadex.envs.spec import CONTROL_FREQ as SPEC_CONTROL_FREQ
from adadex.envs.spec import HORIZON, SUCCESS_LIFT, EnvSpec
from adadex.io import write_json_atomic
from adadex.provenance import git_commit, machine
from adadex.robot import ACTUATED_JOINTS, REFERENCE_JOINTS
from adadex.skills.library import Skill, SkillError, SkillLibrary, check_skill_policy, load_skill_policy
from adadex.skills.selectors import Selector

CONTROL_FREQ = float(SPEC_CONTROL_FREQ)  # a float: the exported trajectories record 20.0
SCENE_TASK = {"standing": "bleach_bottom", "lying": "bleach_lying"}


@dataclass(frozen=True)
class TaskSpec:
    key: str
    scene: str  # standing | lying
    instruction: str
    preference: str  # "none" | "bottom" | "top"
    accepted: tuple[str, ...] | None  # skill names that satisfy the task; None = any


TASKS: dict[str, TaskSpec] = {
    t.key: t
    for t in (
        TaskSpec("T1", "standing", "Pick up the bleach bottle.", "none", None),
        TaskSpec("T2", "standing", "Pick up the bleach bottle, grasping it at the bottom.", "bottom", ("bleach_bottom",)),
        TaskSpec("T3", "standing", "Pick up the bleach bottle, grasping it at the top.", "top", ("bleach_upper_middle",)),
        TaskSpec("T4", "lying", "Pick up the bleach bottle.", "none", None),
        TaskSpec("T5", "lying", "Pick up the bleach bottle, grasping it at the bottom.", "bottom", ("bleach_lying",)),
    )
}


# ---------------------------------------------------------------- sim adapter (adadex.envs contract)


def default_env_factory(task: str, seed: int | None = None, render_mode: str | None = None) -> Any:
    """The skill protocol's env: one CPU sub-env of `task` with the spec's defaults (sparse reward), its
    observation carrying the trajectory reward's state as the training env's does (env.observe_reward_state;
    a policy trained without it gets the observation without that last value, PolicyExecutor)."""
    return EnvSpec(task, kwargs={"observe_reward_state": True}).make(seed=seed, render_mode=render_mode)


def _np(x: Any) -> np.ndarray:
    if hasattr(x, "detach"):
        x = x.detach().cpu().numpy()
    return np.asarray(x, dtype=np.float64)


def object_pose(env: Any) -> np.ndarray:
    """[7] world object pose (pos + quat wxyz) of sub-env 0."""
    return _np(env.unwrapped.evaluate()["obj_pose"]).reshape(-1, 7)[0]


def set_object_pose(env: Any, pose7: Any) -> Any:
    """Put the object at `pose7` (world, pos + quat wxyz), at rest, through the env's public
    `set_object_pose` (which also resets obj_init_pose and the reward's episode state); return the
    fresh observation."""
    import torch

    u = env.unwrapped
    if not hasattr(u, "set_object_pose"):
        raise SkillError(f"env {type(u).__name__} has no set_object_pose(pose7, env_idx=None)")
    u.set_object_pose(torch.as_tensor(np.asarray(pose7, dtype=np.float32).reshape(1, 7)))
    return u.get_obs()


def robot_qpos17(env: Any) -> np.ndarray:
    """[17] robot joint positions of sub-env 0 in REFERENCE_JOINTS order (mapped by joint name)."""
    robot = env.unwrapped.agent.robot
    names = [j.name for j in robot.get_active_joints()]
    q = _np(robot.get_qpos()).reshape(-1, len(names))[0]
    return np.array([q[names.index(n)] for n in REFERENCE_JOINTS])


def command_targets(env: Any, target17: np.ndarray) -> Any:
    """Drive the actuated joints toward absolute targets for one control step; returns step()'s tuple."""
    import torch

    u = env.unwrapped
    agent = u.agent
    t13 = np.asarray(target17, dtype=np.float64)[[REFERENCE_JOINTS.index(n) for n in ACTUATED_JOINTS]]
    setter = getattr(u, "set_actuated_targets", None) or getattr(agent, "set_actuated_targets", None)
    if setter is not None:  # absolute targets, then a zero delta action (the controller adds it to the target)
        setter(torch.as_tensor(t13, dtype=torch.float32).reshape(1, 13))
        return env.step(torch.zeros(1, 13))
    # fallback: a delta action from the current targets (or positions), clipped to the action space
    cur = _np(agent.actuated_targets()).reshape(-1)[:13] if hasattr(agent, "actuated_targets") else \
        robot_qpos17(env)[[REFERENCE_JOINTS.index(n) for n in ACTUATED_JOINTS]]
    space = env.action_space
    delta = np.clip(t13 - cur, np.asarray(space.low).reshape(-1)[-13:], np.asarray(space.high).reshape(-1)[-13:])
    return env.step(torch.as_tensor(delta, dtype=torch.float32).reshape(1, 13))


def try_render(env: Any) -> np.ndarray | None:
    try:
        from adadex.envs import render_camera_image

        img = render_camera_image(env)
    except Exception:
        return None
    if img is None:
        return None
    a = _np(img) if not isinstance(img, np.ndarray) else img
    a = a[0] if a.ndim == 4 else a
    return a.astype(np.uint8) if a.dtype != np.uint8 else a


# ---------------------------------------------------------------- executors


@dataclass
class Rollout:
    qpos: np.ndarray  # [H+1, 17] measured joint positions, REFERENCE_JOINTS order
    targets: np.ndarray  # [H, 17] PD targets held during each step (NaN where the env does not expose them)
    obj_pose: np.ndarray  # [H+1, 7]
    success: bool
    frames: list[np.ndarray] | None = None

    @property
    def lift(self) -> float:
        return float(self.obj_pose[-1, 2] - self.obj_pose[0, 2])

    @property
    def max_lift(self) -> float:
        """The highest lift at any step: a skill that lifts and then drops the object has max_lift >= 0.2 m and no
        success (success is the lift at the episode's end)."""
        return float(np.max(self.obj_pose[:, 2] - self.obj_pose[0, 2]))


def rollout(env: Any, obs: Any, step_fn: Callable[[int, Any], Any], horizon: int = HORIZON,
            render: bool = False) -> Rollout:
    """Run `horizon` control steps; step_fn(t, obs) performs one env step and returns (obs, target17|None)."""
    qs, poses, tgts = [robot_qpos17(env)], [object_pose(env)], []
    frames = [] if render else None
    if render:
        f = try_render(env)
        frames = [f] if f is not None else None
    for t in range(horizon):
        obs, tgt = step_fn(t, obs)
        tgt = _commanded17(env, tgt)
        qs.append(robot_qpos17(env))
        poses.append(object_pose(env))
        tgts.append(np.full(17, np.nan) if tgt is None else np.asarray(tgt, dtype=np.float64))
        if frames is not None:
            f = try_render(env)
            if f is not None:
                frames.append(f)
    q, p = np.stack(qs), np.stack(poses)
    if not np.all(np.isfinite(q)) or not np.all(np.isfinite(p)):
        raise SkillError("simulation state became NaN during the rollout")
    return Rollout(q, np.stack(tgts) if tgts else np.zeros((0, 17)), p, bool(p[-1, 2] - p[0, 2] >= SUCCESS_LIFT),
                   frames or None)


def _commanded17(env: Any, fallback: Any) -> Any:
    """The PD targets the controller holds now (17, mimic joints from their q1), else `fallback`."""
    agent = env.unwrapped.agent
    if not hasattr(agent, "actuated_targets"):
        return fallback
    from adadex.robot import expand_hand

    t13 = _np(agent.actuated_targets()).reshape(-1, 13)[0]
    return np.concatenate([t13[:7], expand_hand(t13[7:])])


def reference_targets(qpos, horizon: int = HORIZON) -> np.ndarray:
    """Per-step absolute targets [horizon, 17] from a reference (a RobotReference, or its qpos [T, 17]),
    on the env's own frame schedule: a real-time reference at its frame rate, an older one spread."""
    from adadex.envs import reference_schedule

    if hasattr(qpos, "qpos"):  # a RobotReference: its own schedule (target of step t = frame at its end)
        idx = np.asarray(reference_schedule(qpos, horizon, control_freq=int(CONTROL_FREQ)))
        return np.asarray(qpos.qpos, dtype=np.float64)[idx]

    class _Ref:  # a bare qpos array: the spread schedule of the version-1 references
        num_frames = int(np.asarray(qpos).shape[0])

    idx = np.asarray(reference_schedule(_Ref(), horizon + 1))[1:]  # target of step t = frame of step t + 1
    return np.asarray(qpos, dtype=np.float64)[idx]


def track(env: Any, obs: Any, targets: np.ndarray, render: bool = False) -> Rollout:
    """Follow absolute joint targets [H, 17] (one per control step): the tracking-controller model."""

    def step(t: int, o: Any) -> Any:
        out = command_targets(env, targets[t])
        return out[0], targets[t]

    return rollout(env, obs, step, horizon=len(targets), render=render)


def load_reference_qpos(name: str):
    """The skill's RobotReference (reference_targets reads its qpos and schedule)."""
    from adadex.retarget import load_reference  # builds + caches if missing

    return load_reference(name)


class ReplayExecutor:
    """Open-loop replay of the skill's reference as joint targets (no trained policy; labelled so)."""

    label = "reference-replay"
    kind = "replay"

    def __init__(self, reference_loader: Callable[[str], np.ndarray] | None = None) -> None:
        self._cache: dict[str, np.ndarray] = {}
        self._load = reference_loader or load_reference_qpos

    def __call__(self, env: Any, skill: Skill, obs: Any, horizon: int = HORIZON, render: bool = False) -> Rollout:
        if skill.reference not in self._cache:
            try:
                qpos = self._load(skill.reference)
            except SkillError:
                raise
            except Exception as e:  # ReferenceError and friends: one line
                raise SkillError(f"skill {skill.name!r}: cannot load reference {skill.reference!r}: "
                                 f"{str(e).splitlines()[0] if str(e) else type(e).__name__}") from None
            self._cache[skill.reference] = reference_targets(qpos, horizon)
        return track(env, obs, self._cache[skill.reference], render=render)


class PolicyExecutor:
    """The skill's trained policy (adadex.rl.load_policy), acting deterministically on the env's observation."""

    label = "trained"
    kind = "policy"

    def __init__(self, device: str = "cpu", root: str | None = None) -> None:
        self.device, self.root = device, root  # root: runs dir for relative manifest checkpoints (--runs-dir)
        self._cache: dict[str, Any] = {}

    @property
    def checkpoints(self) -> dict[str, Any]:
        """Provenance of the policies loaded so far: skill -> {checkpoint, global_step, train_task, train_horizon}."""
        return {n: {"checkpoint": str(getattr(p, "path", "")), "global_step": getattr(p, "global_step", None),
                    "train_task": getattr(p, "task", None), "train_horizon": getattr(p, "horizon", None)}
                for n, p in self._cache.items()}

    def __call__(self, env: Any, skill: Skill, obs: Any, horizon: int = HORIZON, render: bool = False) -> Rollout:
        import torch

        if skill.name not in self._cache:
            self._cache[skill.name] = load_skill_policy(skill, device=self.device, root=self.root)
        policy = self._cache[skill.name]
        check_skill_policy(skill, policy, horizon)  # its observation counts steps of its own episode length

        def step(t: int, o: Any) -> Any:
            x = torch.as_tensor(o, dtype=torch.float32).reshape(1, -1)
            if x.shape[-1] == policy.obs_dim + 1 and not policy.observes_reward_state:
                x = x[:, :-1]  # trained on the observation without the reward state (its last value)
            try:
                a = policy.act(x)
            except ValueError as e:  # e.g. observation size differs from the checkpoint's
                raise SkillError(f"skill {skill.name!r}: {str(e).splitlines()[0]}") from None
            return env.step(a)[0], None

        return rollout(env, obs, step, horizon=horizon, render=render)


class EditRuleExecutor:
    """The skill's trained edit policy (algo=edit_policy, beyond the paper): its EditRule (edit_rule.npz beside the
    run's metrics.json, at the manifest's checkpoint sub-path of `results_root`) picks an edit from the object's
    pose, the skill's reference is edited and moved with the object (adadex.retarget.edit.edit_and_move) and
    replayed open loop, as in training (PD-lag lead, deltas clipped to the action bounds)."""

    label = "edit-policy"
    kind = "edit_policy"

    def __init__(self, results_root: str | None = None) -> None:
        self.results_root = results_root
        self._cache: dict[str, Any] = {}

    @property
    def checkpoints(self) -> dict[str, Any]:
        from adadex.provenance import repo_relative

        return {n: {"edit_rule": repo_relative(path), "reference_hash": rule.reference_hash}
                for n, (rule, _, path) in self._cache.items()}

    def _load(self, skill: Skill):
        from adadex.retarget.edit import EDIT_RULE_NAME, EditRule

        m = skill.metrics_path(self.results_root)
        path = None if m is None else m.parent / EDIT_RULE_NAME
        if path is None or not path.is_file():
            raise SkillError(f"skill {skill.name!r}: no edit rule at {path} (train it: python run.py +exp=edit_policy "
                             f"env={skill.task}, results in the manifest's checkpoint sub-path)")
        try:
            rule = EditRule.load(path)
        except ValueError as e:
            raise SkillError(f"skill {skill.name!r}: {e}") from None
        ref = load_reference_qpos(skill.reference)
        if ref.content_hash() != rule.reference_hash:
            raise SkillError(f"skill {skill.name!r}: edit rule {path} was trained on reference {rule.reference_hash}, "
                             f"not on {skill.reference!r} ({ref.content_hash()})")
        return rule, ref, path

    def __call__(self, env: Any, skill: Skill, obs: Any, horizon: int = HORIZON, render: bool = False) -> Rollout:
        from adadex.envs.agent import pd_lead_steps
        from adadex.envs.replay import replay_delta, replay_targets
        from adadex.retarget.edit import edit_and_move, object_shift

        if skill.name not in self._cache:
            self._cache[skill.name] = self._load(skill)
        rule, ref, _ = self._cache[skill.name]
        dxy, yaw = object_shift(ref, object_pose(env).astype(np.float64))
        moved = edit_and_move(ref, rule.edit_for(dxy, yaw), dxy, yaw)
        freq = int(env.unwrapped.control_freq)
        targets = replay_targets(moved, horizon, freq, pd_lead_steps(freq))
        lo, hi = env.action_space.low, env.action_space.high

        def step(t: int, o: Any) -> Any:
            return env.step(np.clip(replay_delta(env, targets[t]), lo, hi))[0], None

        return rollout(env, obs, step, horizon=horizon, render=render)


class NoExecutor:
    """Selection only: nothing is executed (Table III, P(skill | task), without trained policies)."""

    label = "none"
    kind = "none"

    def __call__(self, *a: Any, **kw: Any) -> Rollout:
        raise SkillError("executor 'none' runs no skill (selection only)")


EXECUTORS = ("policy", "replay", "edit_policy", "none")


def make_executor(kind: str, **kw: Any) -> Any:
    if kind == "replay":
        return ReplayExecutor(**kw)
    if kind == "policy":
        return PolicyExecutor(**kw)
    if kind == "edit_policy":
        return EditRuleExecutor(**kw)
    if kind == "none":
        return NoExecutor()
    raise SkillError(f"unknown executor {kind!r}; known: {', '.join(EXECUTORS)}")


# ---------------------------------------------------------------- protocol


class _Envs:
    """One env per task name, built on first use (at most three for the bleach protocol)."""

    def __init__(self, factory: Callable[..., Any], seed: int, cache: dict | None = None) -> None:
        self.factory, self.seed = factory, seed
        self.owned = cache is None
        self.envs = {} if cache is None else cache

    def get(self, task: str) -> Any:
        if task not in self.envs:
            self.envs[task] = self.factory(task, seed=self.seed)
        return self.envs[task]

    def close(self) -> None:
        if not self.owned:  # the caller's cache: the caller closes them
            return
        for e in self.envs.values():
            if hasattr(e, "close"):
                e.close()


def _skills_modified() -> list[str] | None:
    """Files under adadex/skills (the selectors, manifest and instruction set) that differ from the commit
    in git_commit; [] = the selection code is the committed one even when other parts of the tree are dirty."""
    import subprocess

    root = Path(__file__).resolve().parents[2]
    try:
        out = subprocess.run(["git", "status", "--porcelain", "--", "adadex/skills"], cwd=root, capture_output=True,
                             text=True, timeout=10)
    except (OSError, subprocess.SubprocessError):
        return None
    return [line[3:] for line in out.stdout.splitlines()] if out.returncode == 0 else None


def run_protocol(
    selector: Selector,
    library: SkillLibrary | None = None,
    executor: Any = None,
    trials: int = 25,
    seed: int = 0,
    tasks: list[str] | None = None,
    env_factory: Callable[..., Any] | None = None,
    out_dir: str | Path | None = None,
    backend: str | None = None,
    horizon: int = HORIZON,
    use_images: bool = True,
    log: Callable[[str], None] | None = None,
    env_cache: dict | None = None,
    command: str | None = None,
) -> dict[str, Any]:
    """Run the protocol; write `<out_dir>/<backend>/selection.json` atomically when out_dir is given.

    env_cache: a dict task -> env to reuse across calls (left open); by default envs are built and closed here.
    command: the command line to record (the CLI passes its own).
    """
    lib = library or SkillLibrary.load()
    executor = executor or make_executor("policy")
    env_factory = env_factory or default_env_factory
    backend = backend or getattr(selector, "name", "unknown")
    if trials < 1:
        raise SkillError(f"trials must be >= 1, got {trials}")
    keys = tasks or list(TASKS)
    for k in keys:
        if k not in TASKS:
            raise SkillError(f"unknown task {k!r}; known: {list(TASKS)}")
    envs = _Envs(env_factory, seed, env_cache)
    t0 = time.time()
    kind = getattr(executor, "kind", "policy")
    execute = kind != "none"
    result: dict[str, Any] = {"backend": backend, "tasks": {}, "executor": kind,
                              "policies": getattr(executor, "label", "trained"),
                              "budget": f"trials={trials}", "trials_per_task": trials, "horizon": horizon,
                              "seed": seed, "git_commit": git_commit(), "skills_code_modified": _skills_modified(),
                              "command": command, "machine": machine(), "skills": lib.names,
                              "guard": getattr(selector, "guard", True),
                              "success_definition": f"lift >= {SUCCESS_LIFT} m at episode end AND selected skill "
                                                    "in the task's accepted set"}
    if not execute:
        result["note"] = ("selection only (--executor none): no skill was executed, so success, executed_success "
                          "and the per-trial lifted/lift_m/max_lift_m/success are null; P(skill | task) = selected / trials")
    images_used = 0
    try:
        for ti, key in enumerate(keys):
            spec = TASKS[key]
            counts = {n: 0 for n in lib.names}
            n_success, n_exec, n_once, per_trial = 0, 0, 0, []
            for k in range(trials):
                trial_seed = int(seed * 100_000 + (ti + 1) * 1000 + k)
                scene_env = envs.get(SCENE_TASK[spec.scene])
                scene_env.unwrapped.set_pose_noise(1.0)
                scene_env.reset(seed=trial_seed)
                pose = object_pose(scene_env)
                image = try_render(scene_env) if use_images else None
                images_used += image is not None
                sel = selector.select(image, spec.instruction, lib.skills,
                                      scene={"obj_pose": pose, "object": lib.object or "bleach"})
                skill = lib.get(sel.name)
                counts[skill.name] += 1
                accepted = spec.accepted is None or skill.name in spec.accepted
                trial = {"seed": trial_seed, "obj_pose": [round(float(v), 5) for v in pose], "skill": skill.name,
                         "accepted": accepted, "lifted": None, "lift_m": None, "max_lift_m": None, "success": None,
                         "rationale": sel.rationale}
                if execute:
                    env = envs.get(skill.task)
                    env.unwrapped.set_pose_noise(0.0)
                    env.reset(seed=trial_seed)
                    obs = set_object_pose(env, pose)
                    ro = executor(env, skill, obs, horizon=horizon)
                    ok = bool(ro.success and accepted)
                    n_exec += ro.success
                    n_once += ro.max_lift >= SUCCESS_LIFT
                    n_success += ok
                    trial.update(lifted=ro.success, lift_m=round(ro.lift, 4), max_lift_m=round(ro.max_lift, 4), success=ok)
                per_trial.append(trial)
                if log:
                    log(f"{key} trial {k + 1}/{trials}: {skill.name} accepted={accepted} "
                        f"lifted={trial['lifted']} success={trial['success']}")
            result["tasks"][key] = {"trials": trials, "instruction": spec.instruction, "scene": spec.scene,
                                    "preference": spec.preference,
                                    "accepted": list(spec.accepted) if spec.accepted else "any",
                                    "selected": counts, "selected_accepted": sum(p["accepted"] for p in per_trial),
                                    "success": n_success if execute else None,
                                    "executed_success": n_exec if execute else None,
                                    # lifted >= SUCCESS_LIFT at some step (then maybe dropped): not a success here
                                    "executed_lifted_once": n_once if execute else None,
                                    "per_trial": per_trial}
    finally:
        envs.close()
    if hasattr(executor, "checkpoints"):
        result["checkpoints"] = executor.checkpoints
    result["images"] = images_used
    result["wall_clock_s"] = round(time.time() - t0, 2)
    if out_dir is not None:
        write_json_atomic(Path(out_dir) / backend / "selection.json", result)
    return result
