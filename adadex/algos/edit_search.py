"""Demonstration editing as a single-step decision, solved by the cross-entropy method (beyond the paper).

The decision is one `ReferenceEdit` (hand base moved toward / beside / above the object, finger flexors
closed further) for the whole reference; the edited reference is then replayed open loop (optionally
object-centric: moved with the object's initial pose). The return of the decision is the episode's
binary success, plus a lift-shaped partial credit below success (project choice; DemoGrasp, arXiv
2509.22149, trains the same kind of decision with RL on the binary reward). Every simulated control step
of every candidate's rollout counts toward the budget, as PPO's frames do.

Each iteration (one CEM generation) appends a curve row, evaluates the current mean edit on held-out
poses (test_success_rate) and checkpoints the search state atomically, so a killed search resumes at its
last generation. Step accounting: with `select=last` the held-out episodes only watch the search (they
are not counted, as PPO's evaluation is not); with `select=best_heldout` they choose the edit that is
tested, so their steps count toward the budget, `total_steps` and the curve's `step` (every simulated
step that influences the reported result; `train_steps` and `heldout_steps` give the split). The final
test's own episodes are the measurement and are never counted (`test_steps`).

Fixed pose (sigma = 0): on the CPU backend every episode of one edit is the same deterministic episode
(an episode does not depend on the one before it), so a test at sigma 0 is one case whatever its episode
count: `test_cases` = 1 and `test_distinct_outcomes` says how many different (success, lift, length)
outcomes its episodes gave (1 = deterministic, as expected). With `select=best_heldout` at sigma 0 the
held-out case is the test case itself (`selected_on_test_case`).

`python -m adadex.algos.edit_search retest DIR ...` re-runs a finished search's final test (and, with
--heldout, its per-generation held-out tests) with the reference it was made with (--reference).
"""

from __future__ import annotations

import json
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from adadex.algos import Job, Outcome, cem, register
from adadex.algos.episode_score import lift_score
from adadex.config import EDIT_PARAMS, EditSearchConf
from adadex.envs.spec import CONTROL_FREQ, HORIZON, EnvSpec
from adadex.io import write_json_atomic
from adadex.run_config import curriculum_config, env_spec, eval_episode_count, eval_pose_split
from adadex.run_config import env_kwargs as config_env_kwargs  # the run functions take an env_kwargs argument

if TYPE_CHECKING:  # heavy imports stay lazy
    from adadex.curriculum import Curriculum
    from adadex.retarget.edit import ReferenceEdit
    from adadex.retarget.reference import RobotReference

PARAMS = EDIT_PARAMS
# Reset seeds of the three kinds of episodes never meet: training rollouts use
# 1e6 * (seed + 1) + (generation * population + candidate) * episodes_per_candidate + episode (< 1e6 per seed
# for any budget below ~1e8 steps), the per-generation held-out test and the final test protocol their own bases.
HELDOUT_SEED_BASE = 900_000_000
FINAL_TEST_SEED_BASE = 950_000_000
# [ours] eval.pose_split: the 950M poses were looked at while the edit policy, its grasp yaw and the start
# check were designed, so they are the development split; the final split's poses (980M) decide a result once
# and were used by no development step.
TEST_SEED_BASES = {"development": FINAL_TEST_SEED_BASE, "final": 980_000_000}


def heldout_seed(seed: int) -> int:
    return HELDOUT_SEED_BASE + 1000 * int(seed)


def final_test_seed(seed: int, split: str = "development") -> int:
    """Reset seed of the final test's first episode of run seed `seed` (episode k: + k, up to 1000 per seed) on
    the pose split `split` (eval.pose_split)."""
    if split not in TEST_SEED_BASES:
        raise ValueError(f"eval.pose_split must be one of {', '.join(TEST_SEED_BASES)}, got {split!r}")
    return TEST_SEED_BASES[split] + 1000 * int(seed)


def rollout(env, reference, object_centric: bool, horizon: int, lead: int | None = None) -> tuple[bool, float, int]:
    """One open-loop episode of `reference` in `env` (already reset). Returns (success, max lift, steps)."""
    from adadex.envs.replay import replay_reference
    from adadex.retarget.edit import object_shift, transform_reference

    ref = reference
    if object_centric:
        pose = env.unwrapped.obj_init_pose[0].cpu().numpy().astype(np.float64)
        dxy, yaw = object_shift(reference, pose)
        if np.abs(dxy).max() > 1e-6 or abs(yaw) > 1e-6:
            ref = transform_reference(reference, dxy, yaw)
    res = replay_reference(env, ref, horizon, lead=lead)
    return res.success, res.max_lift, int(env.unwrapped.elapsed_steps.reshape(-1)[0])


@dataclass
class SearchState:
    mean: list[float]
    std: list[float]
    step: int = 0
    generation: int = 0
    first_success_step: int | None = None  # counted steps (see counted_steps) at the first training success
    heldout_steps: int = 0  # simulated steps of the per-generation held-out tests so far
    rng: dict | None = None
    curriculum: dict | None = None
    config_hash: str | None = None
    rows: list[dict] = field(default_factory=list)


class EditSearch:
    """CEM over ReferenceEdit for one task; `run(total_steps)` returns the final SearchState."""

    def __init__(self, env, reference, cfg: EditSearchConf, curriculum: Curriculum, seed: int, horizon: int,
                 eval_sigma: float, state_path: Path | None = None, config_hash: str | None = None,
                 resume: str = "auto"):
        self.env, self.reference, self.cfg, self.curriculum = env, reference, cfg, curriculum
        self.horizon, self.eval_sigma, self.seed = int(horizon), float(eval_sigma), int(seed)
        self.lo, self.hi = np.asarray(cfg.lower, dtype=np.float64), np.asarray(cfg.upper, dtype=np.float64)
        if self.lo.shape != (len(PARAMS),) or self.hi.shape != (len(PARAMS),) or not np.all(self.hi > self.lo):
            raise ValueError(f"edit search: lower/upper must be {len(PARAMS)} values ({', '.join(PARAMS)}) with upper > lower")
        if not 1 <= cfg.elites <= cfg.population:
            raise ValueError(f"edit search: need 1 <= elites <= population, got {cfg.elites} / {cfg.population}")
        self.rng = np.random.default_rng(self.seed)
        width = self.hi - self.lo
        start = np.clip(np.asarray(cfg.init_mean, dtype=np.float64), self.lo, self.hi)
        if start.shape != (len(PARAMS),):
            raise ValueError(f"edit search: init_mean must be {len(PARAMS)} values ({', '.join(PARAMS)})")
        self.state = SearchState(mean=start.tolist(), std=(cfg.init_std_fraction * width).tolist(),
                                 config_hash=config_hash)
        self.state_path = state_path
        resume = str(resume).lower()
        exists = state_path is not None and state_path.exists()
        if resume == "true" and not exists:
            raise RuntimeError(f"resume=true but no search state at {state_path}")
        if exists and resume != "false":
            self._load(state_path)
            if self.state.config_hash != config_hash:
                raise RuntimeError(f"search state {state_path} was written by a different config; pass resume=false to start over")

    # ---- state -----------------------------------------------------------------------------
    def _save(self) -> None:
        if self.state_path is None:
            return
        self.state.rng = self.rng.bit_generator.state
        self.state.curriculum = self.curriculum.state_dict()
        write_json_atomic(self.state_path, asdict(self.state))

    def _load(self, path: Path) -> None:
        data = json.loads(path.read_text())
        self.state = SearchState(**data)
        if self.state.rng is not None:
            self.rng.bit_generator.state = self.state.rng
        if self.state.curriculum is not None:
            self.curriculum.load_state_dict(self.state.curriculum)

    @property
    def counts_heldout(self) -> bool:
        """The held-out tests choose the tested edit (select=best_heldout): their steps count."""
        return self.cfg.select == "best_heldout"

    @property
    def counted_steps(self) -> int:
        """Every simulated step that influences the reported result: training rollouts, plus the held-out
        tests when they select the edit."""
        return self.state.step + (self.state.heldout_steps if self.counts_heldout else 0)

    # ---- evaluation ------------------------------------------------------------------------
    def edit_of(self, x: np.ndarray) -> ReferenceEdit:
        from adadex.retarget.edit import ReferenceEdit

        return ReferenceEdit(**{k: float(v) for k, v in zip(PARAMS, x)}, ramp=self.cfg.ramp)

    def _episodes(self, ref, sigma: float, n: int, seed0: int) -> list[tuple[bool, float, int]]:
        u = self.env.unwrapped
        u.set_pose_noise(float(sigma))
        out = []
        for i in range(n):
            self.env.reset(seed=seed0 + i)
            out.append(rollout(self.env, ref, self.cfg.object_centric, self.horizon, self.cfg.replay_lead))
        return out

    def test(self, x: np.ndarray, episodes: int, sigma: float, seed: int) -> dict:
        from adadex.retarget.edit import edit_reference

        ref = edit_reference(self.reference, self.edit_of(x))
        res = self._episodes(ref, sigma, episodes, seed)
        succ = np.array([r[0] for r in res], dtype=float)
        return {"test_success_rate": float(succ.mean()) if len(succ) else float("nan"),
                "test_max_lift": float(np.mean([r[1] for r in res])) if res else float("nan"),
                "test_episodes": len(res), "test_sigma": float(sigma),
                "test_cases": 1 if float(sigma) == 0.0 and res else len(res),  # distinct initial object poses
                "test_distinct_outcomes": len({(bool(r[0]), round(float(r[1]), 9), int(r[2])) for r in res}),
                "test_steps": int(sum(r[2] for r in res))}

    # ---- one generation --------------------------------------------------------------------
    def generation(self) -> dict:
        from adadex.retarget.edit import edit_reference

        c, st = self.cfg, self.state
        t0 = time.time()
        sigma = self.curriculum.sigma
        mean, std = np.asarray(st.mean), np.asarray(st.std)
        xs = cem.sample(self.rng, mean, std, self.lo, self.hi, c.population, uniform=st.generation < c.uniform_generations)
        scores, successes, steps = [], [], 0
        success_lift = float(self.env.unwrapped.success_lift)
        base = self.counted_steps  # counted steps before this generation
        for i, x in enumerate(xs):
            ref = edit_reference(self.reference, self.edit_of(x))
            # distinct, resume-safe reset seeds: (seed, generation, candidate, episode)
            seed0 = 1_000_000 * (self.seed + 1) + (st.generation * c.population + i) * c.episodes_per_candidate
            res = self._episodes(ref, sigma, c.episodes_per_candidate, seed0)
            scores.append(float(np.mean([lift_score(bool(r[0]), r[1], success_lift, c.lift_credit, c.lift_floor)
                                         for r in res])))
            successes.extend(bool(r[0]) for r in res)
            for r in res:
                steps += r[2]
                if r[0] and st.first_success_step is None:
                    st.first_success_step = base + steps
        st.step += steps
        self.curriculum.update(self.counted_steps, successes)
        a = c.smoothing if st.generation >= c.uniform_generations else 1.0  # a uniform generation sets the Gaussian
        new_mean, new_std = cem.update(xs, scores, mean, std, self.lo, self.hi, c.elites, a, c.min_std_fraction,
                                       tie_break=self.rng)  # equal scores (e.g. all 0): unbiased elites
        st.mean, st.std = new_mean.tolist(), new_std.tolist()
        st.generation += 1
        test = self.test(np.asarray(st.mean), c.test_episodes, self.eval_sigma, seed=heldout_seed(self.seed))
        st.heldout_steps += test["test_steps"]
        wall = time.time() - t0
        row = {
            "step": self.counted_steps, "train_step": st.step, "heldout_steps_total": st.heldout_steps,
            "success_rate": float(np.mean(successes)), "sigma": sigma,
            "demo_progress": "", "contact_rate": "", "episode_return": float(np.mean(scores)),
            "episodes": len(successes), "frames_per_s": steps / max(wall, 1e-9),
            "wall_clock_s": (st.rows[-1]["wall_clock_s"] if st.rows else 0.0) + wall,
            "generation": st.generation, "best_score": float(np.max(scores)),
            **{f"mean_{k}": float(v) for k, v in zip(PARAMS, st.mean)},
            **{f"std_{k}": float(v) for k, v in zip(PARAMS, st.std)},
            **test,
        }
        st.rows.append(row)
        self._save()
        return row

    def run(self, total_steps: int, progress=None) -> SearchState:
        while self.counted_steps < total_steps:
            before = self.counted_steps
            row = self.generation()
            if progress is not None:
                progress(row, self.counted_steps - before)
        return self.state


def replay_lead_of(sc: EditSearchConf, control_freq: int) -> int:
    """The replay lead (steps) a search with settings `sc` uses."""
    if sc.replay_lead is not None:
        return int(sc.replay_lead)
    from adadex.envs.agent import pd_lead_steps

    return pd_lead_steps(control_freq)


def search_env(spec: EnvSpec, seed: int):
    """The env the search replays in: `spec` as one CPU sub-env with the sparse success reward."""
    import torch

    torch.set_num_threads(1)
    return spec.replace(num_envs=1, backend="cpu", parallel=False, reward=None).make(seed=seed)


def steps_to(rows: list[dict], key: str, threshold: float) -> int | None:
    """First curve step at which rows[key] >= threshold (None if never)."""
    for r in rows:
        v = r.get(key)
        if isinstance(v, (int, float)) and v == v and v >= threshold:
            return int(r["step"])
    return None


def best_heldout_generation(rows: list[dict]) -> int:
    """The generation (1-based) whose mean edit scored best on the held-out poses; the latest of ties."""
    best, gen = -1.0, len(rows)
    for i, r in enumerate(rows, start=1):
        v = float(r.get("test_success_rate", float("nan")))
        if v >= best:  # NaN compares False: a generation without a held-out test is never picked
            best, gen = v, i
    return gen


def generation_mean(row: dict) -> np.ndarray:
    return np.asarray([float(row[f"mean_{k}"]) for k in PARAMS])


def run_edit_search(cfg, run_dir: Path, env_kwargs: dict | None = None, config_hash: str | None = None
                    ) -> tuple[dict, list[dict], RobotReference]:
    """The `algo=edit_search` job of run.py: search, then the test protocol on the selected edit
    (`search.select`: the final CEM mean, or the generation mean best on the held-out poses).
    Returns (metrics without the run.py base keys, curve rows, the edited reference: the artifact a
    later run trains on, adadex.retarget.edit.edited_reference)."""
    from omegaconf import OmegaConf

    from adadex.curriculum import Curriculum
    from adadex.run_logger import RunLogger

    sc = EditSearchConf(**OmegaConf.to_container(cfg.search, resolve=True))
    total = int(cfg.budget.total_steps)
    env = search_env(env_spec(cfg, env_kwargs), int(cfg.seed))
    ref = env.unwrapped.reference  # the shipped reference, or env.reference's file (run.py passes it in env_kwargs)
    try:
        run_dir.mkdir(parents=True, exist_ok=True)
        search = EditSearch(env, ref, sc, Curriculum(curriculum_config(cfg), total), int(cfg.seed),
                            int(cfg.env.horizon), float(cfg.eval.sigma), state_path=run_dir / "search_state.json",
                            config_hash=config_hash, resume=str(cfg.resume))
        resumed_from = search.counted_steps if search.state.step else None
        logger = RunLogger(run_dir / "tb", tensorboard=cfg.logger.tensorboard, progress_bar=cfg.logger.progress_bar,
                           total=total, initial=search.counted_steps, desc=f"{cfg.exp_name}/{cfg.env.name}/seed_{cfg.seed}")
        t0 = time.time()
        try:
            def progress(row: dict, new_steps: int) -> None:
                logger.scalars(row["step"], {f"search/{k}": v for k, v in row.items() if isinstance(v, (int, float))})
                logger.progress(new_steps, {"success": row["success_rate"], "test": row["test_success_rate"],
                                            "sigma": row["sigma"]})

            state = search.run(total, progress)
        finally:
            logger.close()
        train_wall = time.time() - t0
        episodes = eval_episode_count(cfg)
        t1 = time.time()
        if sc.select == "last":
            selected, mean = len(state.rows), np.asarray(state.mean)
        else:
            selected = best_heldout_generation(state.rows)
            mean = generation_mean(state.rows[selected - 1])
        test = search.test(mean, int(episodes), float(cfg.eval.sigma), seed=final_test_seed(int(cfg.seed), eval_pose_split(cfg)))
        eval_s = time.time() - t1
        edit = search.edit_of(mean).as_dict()
        write_json_atomic(run_dir / "edit.json", {"task": cfg.env.task, "edit": edit})
        rows = state.rows
        frames = sum(r["episodes"] for r in rows)
        metrics = {
            "status": "ok", "total_steps": search.counted_steps, "train_steps": state.step,
            "heldout_steps": state.heldout_steps, "heldout_steps_counted": search.counts_heldout,
            "selected_on_test_case": sc.select == "best_heldout" and float(cfg.eval.sigma) == 0.0,
            **test, "success_at_end": None, "test_pose_split": eval_pose_split(cfg),
            "wall_clock_s": train_wall + eval_s, "train_wall_s": train_wall, "eval_wall_s": eval_s,
            "frames_per_s": state.step / max(sum(r["wall_clock_s"] - (rows[i - 1]["wall_clock_s"] if i else 0.0)
                                                 for i, r in enumerate(rows)), 1e-9) if rows else None,
            "final_sigma": search.curriculum.sigma, "sigma_full_step": search.curriculum.full_step,
            "iterations": state.generation, "select": sc.select, "selected_generation": selected, "resumed_from": resumed_from, "num_envs": 1, "sim_backend": "cpu",
            "reward_kind": "binary_success", "curriculum_mode": cfg.curriculum.mode, "eval_sigma": float(cfg.eval.sigma),
            "run_dir": str(run_dir), "algo": "edit_search", "edit": edit, "train_episodes": frames,
            "first_success_step": state.first_success_step,
            "steps_to_test_80": steps_to(rows, "test_success_rate", 0.8),
            "object_centric": sc.object_centric, "horizon": int(cfg.env.horizon),
            "control_freq": int(cfg.env.control_freq), "replay_lead": replay_lead_of(sc, int(cfg.env.control_freq)),
        }
        from adadex.provenance import git_commit
        from adadex.retarget.edit import edited_reference

        artifact = edited_reference(ref, search.edit_of(mean), {
            "exp": cfg.exp_name, "env": cfg.env.name, "seed": int(cfg.seed), "sweep": cfg.sweep_name,
            "git_commit": git_commit(), "total_steps": search.counted_steps,
            "first_success_step": state.first_success_step, "test_success_rate": test["test_success_rate"],
            "test_sigma": float(cfg.eval.sigma)})
        metrics["edited_reference_hash"] = artifact.content_hash()
        return metrics, rows, artifact
    finally:
        env.close()


DATA_DIR = Path(__file__).resolve().parents[1] / "data"
V1_HASHES = DATA_DIR / "reference_versions_v1.json"
TEST_KEYS = ("test_success_rate", "test_max_lift", "test_episodes", "test_sigma", "test_cases",
             "test_distinct_outcomes", "test_steps")


def v1_reference_hash(task: str) -> str | None:
    """The version-1 reference hash of `task` (adadex/data/reference_versions_v1.json), or None."""
    try:
        return json.loads(V1_HASHES.read_text())["references"].get(task)
    except (OSError, ValueError, KeyError):
        return None


def retest_reference(m: dict, reference: str | None) -> tuple[str | None, str]:
    """(reference file or None = the shipped one, expected reference hash) for re-testing the result `m`.

    reference None: the one the result was made with: its `reference_file`, else the file of its
    `reference_hash` (version 1 or the shipped one); a result without `reference_hash` was made before
    References v2 and uses version 1. "v1" / "shipped" / a path choose explicitly. The file's content hash
    must equal the result's own hash (ValueError otherwise): a re-test never switches reference versions."""
    from adadex.retarget.reference import RobotReference

    task = str(m["env"])
    want = m.get("reference_hash") or v1_reference_hash(task)
    v1_file = DATA_DIR / "references_v1" / f"{task}.npz"
    if reference is None:
        rf = m.get("reference_file")
        from adadex.provenance import REPO_ROOT

        if rf and rf != "shipped" and (Path(rf).is_file() or (REPO_ROOT / rf).is_file()):
            reference = rf if Path(rf).is_file() else str(REPO_ROOT / rf)
        elif m.get("reference_hash") and m["reference_hash"] != v1_reference_hash(task):
            reference = "shipped"
        else:
            reference = "v1"
    path: str | None
    if reference == "v1":
        path = str(v1_file)
    elif reference == "shipped":
        path = None
    else:
        path = str(Path(reference))
    from adadex.retarget import load_reference

    got = (RobotReference.load(path) if path else load_reference(task)).content_hash()
    if want and got != want:
        raise ValueError(f"reference {path or 'shipped'} of {task} has hash {got}, but the result was made with {want}: "
                         "pass the reference it was made with (--reference)")
    return path, got


def _read_curve(path: Path) -> list[dict]:
    import csv

    with path.open() as f:
        return list(csv.DictReader(f))


def _retest_heldout(search: EditSearch, rows: list[dict], sigma: float, seed: int, counted: bool) -> dict:
    """Re-run every generation's held-out test (its mean edit, its episode count, the held-out seeds) in
    place in `rows`; the values before go to `<key>_before_retest`. When the held-out tests select the
    edit (`counted`), `step` becomes training + held-out steps so far (`train_step` keeps the training part)."""
    cum, changed = 0, 0
    for r in rows:
        train_step = int(float(r.get("train_step") or r["step"]))
        n = int(float(r.get("test_episodes") or search.cfg.test_episodes))
        new = search.test(generation_mean(r), n, sigma, seed=heldout_seed(seed))
        for k in ("test_success_rate", "test_max_lift"):
            if f"{k}_before_retest" not in r:
                r[f"{k}_before_retest"] = r.get(k)
        changed += float(r.get("test_success_rate") or "nan") != new["test_success_rate"]
        cum += new["test_steps"]
        r.update(new)
        r["train_step"], r["heldout_steps_total"] = train_step, cum
        r["step"] = train_step + (cum if counted else 0)
    return {"generations": len(rows), "changed_generations": int(changed), "heldout_steps": cum}


RETEST_WHY = ("final test (and, with heldout, the per-generation held-out tests) re-run after episodes became "
              "independent of the previous one (docs/envs.md), with the search's own reference")


def retest(result_dir: Path, episodes: int | None = None, reference: str | None = None, heldout: bool = False,
           why: str = RETEST_WHY) -> dict:
    """Re-run the final test protocol of a finished search (its recorded edit, task, horizon, sigma) on the
    seeds of `final_test_seed`, with the reference the search was made with (`retest_reference`), and
    rewrite its metrics.json test fields, recording the values before under "retest" (with the commit,
    the reference and why). heldout=True also re-runs every generation's held-out test from the curve's
    generation means and rewrites curve.csv; with select=best_heldout it then re-selects the generation,
    tests that edit and counts the held-out steps in total_steps and the curve."""
    from adadex.curriculum import Curriculum, CurriculumConfig
    from adadex.io import write_text_atomic
    from adadex.provenance import git_commit, repo_relative
    from adadex.results import curve_csv, retest_history
    from adadex.retarget.edit import ReferenceEdit

    result_dir = Path(result_dir)
    path = result_dir / "metrics.json"
    m = json.loads(path.read_text())
    if m.get("algo") != "edit_search":
        raise ValueError(f"{path}: not an edit-search result")
    task, seed, sigma = m["env"], int(m["seed"]), float(m["eval_sigma"])
    horizon, freq = int(m.get("horizon", HORIZON)), int(m.get("control_freq", CONTROL_FREQ))
    ref_path, ref_hash = retest_reference(m, reference)
    select = str(m.get("select", "last"))
    # the replay the search used: a result without replay_lead replayed with no lead (docs/history.md)
    lead = int(m.get("replay_lead", 0))
    edit = ReferenceEdit(**m["edit"])
    env = search_env(EnvSpec(task, horizon=horizon, control_freq=freq, reference=ref_path), seed)
    before = {k: m.get(k) for k in ("total_steps", "selected_generation", "steps_to_test_80", "first_success_step",
                                    "edit", "heldout_steps")}
    ref_name = repo_relative(ref_path) if ref_path else "shipped"
    record: dict = {"commit": git_commit(), "reference_file": ref_name, "reference_hash": ref_hash,
                    "seed_base": final_test_seed(seed, m.get("test_pose_split", "development")), "replay_lead": lead}
    try:
        sc = EditSearchConf(object_centric=bool(m["object_centric"]), ramp=edit.ramp, select=select, replay_lead=lead)
        search = EditSearch(env, env.unwrapped.reference, sc, Curriculum(CurriculumConfig(), 1), seed, horizon, sigma)
        x = np.array([getattr(edit, k) for k in PARAMS])
        if heldout:
            rows = _read_curve(result_dir / "curve.csv")
            counted = select == "best_heldout"
            old_steps = [int(float(r.get("train_step") or r["step"])) for r in rows]
            record["heldout"] = _retest_heldout(search, rows, sigma, seed, counted)
            train_steps = old_steps[-1] if old_steps else int(m["total_steps"])
            m["train_steps"], m["heldout_steps"], m["heldout_steps_counted"] = train_steps, record["heldout"]["heldout_steps"], counted
            m["total_steps"] = train_steps + (m["heldout_steps"] if counted else 0)
            fs = m.get("first_success_step")
            if fs is not None and counted:  # training step -> counted step: add the held-out steps before its generation
                for r, s in zip(rows, old_steps):
                    if fs <= s:
                        m["first_success_step"] = int(fs) + int(r["heldout_steps_total"]) - int(r["test_steps"])
                        break
            if counted:
                sel = best_heldout_generation(rows)
                m["selected_generation"] = sel
                x = generation_mean(rows[sel - 1])
                m["edit"] = search.edit_of(x).as_dict()
            m["steps_to_test_80"] = steps_to(rows, "test_success_rate", 0.8)
            write_text_atomic(result_dir / "curve.csv", curve_csv(rows))
        new = search.test(x, int(episodes or m["test_episodes"]), sigma,
                          seed=final_test_seed(seed, m.get("test_pose_split", "development")))
    finally:
        env.close()
    record.update({**retest_history(m, new),  # the run's own test ("original") is kept across retests
                   "previous_search": {k: v for k, v in before.items() if m.get(k) != v},
                   "why": why})
    m["retest"] = record
    m.update(new)
    m["reference_hash"] = ref_hash
    m["reference_file"] = ref_name
    m["selected_on_test_case"] = select == "best_heldout" and sigma == 0.0
    m["replay_lead"] = lead
    write_json_atomic(path, m)
    return m


@register("edit_search")
def edit_search_job(job: Job) -> Outcome:
    """algo=edit_search (beyond the paper): no PPO, a CEM over one reference edit (adadex.algos.edit_search;
    settings in the `search` node)."""
    from adadex.retarget.edit import EDITED_REFERENCE_NAME

    found, rows, edited = run_edit_search(job.cfg, job.run_dir, env_kwargs=config_env_kwargs(job.cfg), config_hash=job.base["config_hash"])
    return Outcome(found, rows, None, f"steps={found['total_steps']} first_success={found['first_success_step']}",
                   artifacts={EDITED_REFERENCE_NAME: edited})


def _main(argv: list[str] | None = None) -> int:
    import argparse

    ap = argparse.ArgumentParser(prog="python -m adadex.algos.edit_search", description="edit-search utilities")
    sub = ap.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("retest", help=retest.__doc__.split(".")[0])
    r.add_argument("result_dirs", nargs="+")
    r.add_argument("--episodes", type=int, default=None, help="test episodes (default: the run's own count)")
    r.add_argument("--reference", default=None,
                   help="v1, shipped or a reference .npz (default: the one the result was made with; none recorded = v1)")
    r.add_argument("--heldout", action="store_true", help="also re-run the per-generation held-out tests (curve.csv)")
    r.add_argument("--why", default=RETEST_WHY, help="the reason recorded in the retest record")
    a = ap.parse_args(argv)
    if a.episodes is not None and a.episodes < 1:
        print("error: --episodes must be >= 1", file=sys.stderr)
        return 2
    for d in a.result_dirs:
        try:
            out = retest(Path(d), a.episodes, a.reference, a.heldout, a.why)
        except (ValueError, OSError, KeyError) as e:
            print(f"error: {d}: {e}", file=sys.stderr)
            return 2
        prev = out["retest"]["previous"]
        extra = "".join(f"; {k} {v} -> {out.get(k)}" for k, v in out["retest"]["previous_search"].items() if k != "edit")
        print(f"{d}: test_success_rate {prev['test_success_rate']} ({prev['test_episodes']} ep) -> "
              f"{out['test_success_rate']} ({out['test_episodes']} ep, {out['test_distinct_outcomes']} distinct outcomes)"
              f"{extra}", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(_main())
