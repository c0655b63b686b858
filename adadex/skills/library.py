"""Skill library: a YAML manifest of trained grasp skills with their descriptions and preconditions.

A skill = a policy checkpoint (may be missing until trained) + the reference it was trained on +
a text description (what the VLM reads) + preconditions (object category, standing | lying).
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from adadex.geometry import quat_to_matrix_np
from adadex.io import read_yaml

DEFAULT_MANIFEST = Path(__file__).with_name("skills.yaml")
REPO_ROOT = Path(__file__).resolve().parents[2]
ORIENTATIONS = ("standing", "lying")
# Project choice: the object stands when its own up-axis (object-frame z) is within 45 deg of world z.
STANDING_COS = float(np.cos(np.deg2rad(45.0)))
# run.py's defaults (conf/config.yaml): checkpoints under runs/, metrics under results/, both at
# <sweep>/<exp>/<env>/seed_<k>/; a manifest's checkpoint is that sub-path (relative to runs_dir).
DEFAULT_RUNS_DIR = "runs"
DEFAULT_RESULTS_DIR = "results"


def _repo_path(p: str | os.PathLike) -> Path:
    q = Path(p).expanduser()
    return q if q.is_absolute() else REPO_ROOT / q


class SkillError(ValueError):
    """A skill, manifest or checkpoint problem; the message names it in one line."""


class Policy(Protocol):
    """What the executors need from a trained policy (adadex.rl provides the real one)."""

    def act(self, obs: Any) -> Any:  # obs: Tensor [B, obs_dim] -> action Tensor [B, 13]
        ...


@dataclass(frozen=True)
class Preconditions:
    object: str
    orientation: str  # "standing" | "lying"

    def check(self, obj: str | None, orientation: str | None) -> str | None:
        """None when satisfied, else the reason (one phrase)."""
        if obj is not None and obj != self.object:
            return f"needs a {self.object}, scene has a {obj}"
        if orientation is not None and orientation != self.orientation:
            return f"needs a {self.orientation} {self.object}, the {self.object} is {orientation}"
        return None


@dataclass(frozen=True)
class Skill:
    name: str
    task: str  # env task name for adadex.envs.make_env
    checkpoint: str | None
    reference: str
    description: str
    preconditions: Preconditions
    region: str = ""  # "bottom", "upper_middle", "body", ...
    grasp_height: float | None = None  # 0 = table .. 1 = cap, on the standing object
    success_rate: float | None = None
    extra: dict[str, Any] = field(default_factory=dict)
    runs_dir: str = DEFAULT_RUNS_DIR  # manifest `runs_dir`: root of relative checkpoint paths (run.py's runs_dir)
    results_dir: str = DEFAULT_RESULTS_DIR  # manifest `results_dir`: where run.py put metrics.json (same sub-path)

    def checkpoint_path(self, root: str | os.PathLike | None = None) -> Path | None:
        """Absolute checkpoint path. A relative one resolves against `root` (CLI --runs-dir), else
        $ADADEX_SKILLS_ROOT, else the manifest's runs_dir (relative to the repo root)."""
        if not self.checkpoint:
            return None
        p = Path(self.checkpoint).expanduser()
        if not p.is_absolute():
            p = Path(root or os.environ.get("ADADEX_SKILLS_ROOT") or _repo_path(self.runs_dir)) / p
        return p

    def metrics_path(self, results_root: str | os.PathLike | None = None) -> Path | None:
        """run.py's metrics.json for this checkpoint: <results_dir>/<checkpoint sub-path>/metrics.json."""
        if not self.checkpoint or Path(self.checkpoint).expanduser().is_absolute():
            return None
        return Path(results_root or _repo_path(self.results_dir)) / self.checkpoint / "metrics.json"

    def recorded_success(self, root: str | os.PathLike | None = None,
                         results_root: str | os.PathLike | None = None) -> float | None:
        """Manifest success_rate, else test_success_rate of metrics.json beside the checkpoint, else of
        the run's metrics.json under results_dir (looked up there only when `results_root` is given or
        neither `root` nor $ADADEX_SKILLS_ROOT redirects the checkpoints)."""
        if self.success_rate is not None:
            return float(self.success_rate)
        p = self.checkpoint_path(root)
        if p is None:
            return None
        cands = [p / "metrics.json", p.parent / "metrics.json"]
        if results_root is not None or (root is None and not os.environ.get("ADADEX_SKILLS_ROOT")):
            m = self.metrics_path(results_root)
            if m is not None:
                cands.append(m)
        for cand in cands:
            if cand.is_file():
                try:
                    v = json.loads(cand.read_text()).get("test_success_rate")
                    return None if v is None else float(v)
                except (ValueError, OSError, AttributeError):
                    return None
        return None


_REQUIRED = ("name", "task", "reference", "description", "preconditions")


def _parse_skill(d: Any, where: str, default_object: str | None, runs_dir: str = DEFAULT_RUNS_DIR,
                 results_dir: str = DEFAULT_RESULTS_DIR) -> Skill:
    if not isinstance(d, dict):
        raise SkillError(f"{where}: each skill must be a mapping, got {type(d).__name__}")
    missing = [k for k in _REQUIRED if k not in d]
    if missing:
        raise SkillError(f"{where}: skill {d.get('name', '?')!r} lacks {', '.join(missing)}")
    pre = d["preconditions"]
    if not isinstance(pre, dict) or "orientation" not in pre:
        raise SkillError(f"{where}: skill {d['name']!r}: preconditions need 'orientation' ({'|'.join(ORIENTATIONS)})")
    orient = str(pre["orientation"])
    if orient not in ORIENTATIONS:
        raise SkillError(f"{where}: skill {d['name']!r}: orientation {orient!r} not in {ORIENTATIONS}")
    obj = pre.get("object", default_object)
    if not obj:
        raise SkillError(f"{where}: skill {d['name']!r}: preconditions need 'object'")
    known = set(_REQUIRED) | {"checkpoint", "region", "grasp_height", "success_rate", "runs_dir", "results_dir"}
    sr, gh = _unit_interval(d, "success_rate", where), _unit_interval(d, "grasp_height", where)
    return Skill(
        name=str(d["name"]),
        task=str(d["task"]),
        checkpoint=None if d.get("checkpoint") in (None, "") else str(d["checkpoint"]),
        reference=str(d["reference"]),
        description=str(d["description"]).strip(),
        preconditions=Preconditions(object=str(obj), orientation=orient),
        region=str(d.get("region") or ""),
        grasp_height=None if gh is None else float(gh),
        success_rate=None if sr is None else float(sr),
        extra={k: v for k, v in d.items() if k not in known},
        runs_dir=str(d.get("runs_dir") or runs_dir),
        results_dir=str(d.get("results_dir") or results_dir),
    )


def _unit_interval(d: dict, key: str, where: str) -> float | None:
    """A manifest field on the 0..1 scale (None when absent): a number outside it, or no number, is refused."""
    v = d.get(key)
    if v is None:
        return None
    try:
        x = float(v)
    except (TypeError, ValueError):
        raise SkillError(f"{where}: skill {d['name']!r}: {key} {v!r} is not a number") from None
    if not 0.0 <= x <= 1.0:  # NaN fails too
        raise SkillError(f"{where}: skill {d['name']!r}: {key} {v} outside [0, 1]")
    return x


@dataclass
class SkillLibrary:
    skills: list[Skill]
    object: str | None = None
    path: Path | None = None
    runs_dir: str = DEFAULT_RUNS_DIR
    results_dir: str = DEFAULT_RESULTS_DIR

    @classmethod
    def load(cls, path: str | os.PathLike | None = None) -> SkillLibrary:
        path = Path(path) if path is not None else DEFAULT_MANIFEST
        data = read_yaml(path, SkillError, "skill manifest")
        if not isinstance(data, dict) or not isinstance(data.get("skills"), list) or not data["skills"]:
            raise SkillError(f"skill manifest {path}: needs a non-empty 'skills' list")
        obj = data.get("object")
        runs_dir = str(data.get("runs_dir") or DEFAULT_RUNS_DIR)
        results_dir = str(data.get("results_dir") or DEFAULT_RESULTS_DIR)
        skills = [_parse_skill(d, str(path), obj, runs_dir, results_dir) for d in data["skills"]]
        names = [s.name for s in skills]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise SkillError(f"skill manifest {path}: duplicate skill names {dup}")
        return cls(skills=skills, object=obj, path=path, runs_dir=runs_dir, results_dir=results_dir)

    @property
    def names(self) -> list[str]:
        return [s.name for s in self.skills]

    def get(self, name: str) -> Skill:
        for s in self.skills:
            if s.name == name:
                return s
        raise SkillError(f"unknown skill {name!r}; known: {self.names}")

    def index(self, name: str) -> int:
        return self.names.index(self.get(name).name)

    def __len__(self) -> int:
        return len(self.skills)

    def __iter__(self):
        return iter(self.skills)

    def __getitem__(self, i: int) -> Skill:
        return self.skills[i]


# ---------------------------------------------------------------- scene / orientation helpers


def quat_wxyz_to_matrix(q: Any) -> np.ndarray:
    """One object quaternion (wxyz, any 4 numbers) -> [3, 3]; a zero quaternion is a SkillError, not NaNs."""
    q = np.asarray(q, dtype=np.float64).reshape(4)
    if np.linalg.norm(q) < 1e-9:
        raise SkillError("object quaternion has zero norm")
    return quat_to_matrix_np(q)


def orientation_from_pose(pose: Any) -> str:
    """'standing' | 'lying' from an object pose: 7-vector (pos + quat wxyz) or a 4x4 / 3x3 matrix.

    The object's up-axis (its own z, the long axis of a standing bottle) is compared with world z.
    """
    a = np.asarray(pose, dtype=np.float64)
    if a.shape == (7,):
        rot = quat_wxyz_to_matrix(a[3:])
    elif a.shape in ((4, 4), (3, 3)):
        rot = a[:3, :3]
    else:
        raise SkillError(f"object pose must be a 7-vector or a 4x4 matrix, got shape {list(a.shape)}")
    up = rot[:, 2]
    return "standing" if abs(float(up[2])) / max(np.linalg.norm(up), 1e-9) >= STANDING_COS else "lying"


@dataclass(frozen=True)
class Scene:
    """What a selector may know about the scene besides the image."""

    orientation: str | None = None  # standing | lying | None (unknown)
    object: str | None = None
    source: str = "unknown"  # "flag", "state", "pose"

    @classmethod
    def coerce(cls, scene: Any) -> Scene:
        """Accept None, 'standing'/'lying', a dict (orientation / obj_pose / object) or a pose."""
        if scene is None:
            return cls()
        if isinstance(scene, Scene):
            return scene
        if isinstance(scene, str):
            if scene not in ORIENTATIONS:
                raise SkillError(f"scene must be one of {ORIENTATIONS}, got {scene!r}")
            return cls(orientation=scene, source="flag")
        if isinstance(scene, dict):
            obj = scene.get("object")
            if scene.get("orientation") is not None:
                return cls(orientation=cls.coerce(str(scene["orientation"])).orientation, object=obj,
                           source=str(scene.get("source", "flag")))
            for key in ("obj_pose", "object_pose", "pose"):
                if scene.get(key) is not None:
                    return cls(orientation=orientation_from_pose(_to_numpy(scene[key])), object=obj, source="state")
            return cls(object=obj)
        return cls(orientation=orientation_from_pose(_to_numpy(scene)), source="pose")


def _to_numpy(x: Any) -> np.ndarray:
    if hasattr(x, "detach"):
        x = x.detach().cpu().numpy()
    a = np.asarray(x, dtype=np.float64)
    if a.ndim == 2 and a.shape[0] == 1 and a.shape[1] == 7:
        a = a[0]
    return a


def feasible(skills: list[Skill] | SkillLibrary, scene: Scene) -> list[tuple[int, Skill, str | None]]:
    """(index, skill, reason-or-None) for every skill; reason None = preconditions hold."""
    return [(i, s, s.preconditions.check(scene.object, scene.orientation)) for i, s in enumerate(skills)]


# ---------------------------------------------------------------- policy loading


def load_skill_policy(skill: Skill, device: str = "cpu", root: str | os.PathLike | None = None,
                      horizon: int | None = None, reference_hash: str | None = None) -> Policy:
    """Load the skill's trained policy through adadex.rl; missing checkpoint, or one trained on another task than
    the skill's (or another episode length than `horizon`, or another reference than `reference_hash`, when
    given) -> one-line SkillError."""
    path = skill.checkpoint_path(root)
    if path is not None and path.is_dir():
        path = path / "checkpoint.pt"  # adadex.rl.checkpoint.CKPT_NAME (run.py's run_dir layout)
    if path is None or not path.exists():
        raise SkillError(
            f"skill {skill.name!r}: checkpoint not found: {path} (train it with `python run.py -m +sweep=skills`, "
            "pass --runs-dir, or use --executor replay|none)"
        )
    try:
        from adadex.rl import load_policy
    except ImportError as e:  # pragma: no cover - adadex.rl always importable in the package
        raise SkillError(f"skill {skill.name!r}: cannot import adadex.rl: {e}") from None
    try:
        policy = load_policy(path, device=device)
    except Exception as e:
        msg = str(e).splitlines()[0] if str(e) else type(e).__name__
        raise SkillError(f"skill {skill.name!r}: cannot load checkpoint {path}: {msg}") from None
    if not hasattr(policy, "act"):
        raise SkillError(f"adadex.rl.load_policy returned {type(policy).__name__} without an act(obs) method")
    check_skill_policy(skill, policy, horizon, reference_hash)
    return policy


def check_skill_policy(skill: Skill, policy: Policy, horizon: int | None = None,
                       reference_hash: str | None = None) -> None:
    """A one-line SkillError when `policy` was trained for another task than the skill's, or another episode
    length / reference than the ones given (LoadedPolicy.check_trained_for; a policy without it passes)."""
    try:
        getattr(policy, "check_trained_for", lambda *a: None)(skill.task, horizon, reference_hash)
    except ValueError as e:
        raise SkillError(f"skill {skill.name!r}: {e}") from None
