"""Bad input (issue 15, item 7): every case is refused with one line before any training starts.

Most cases compose in-process (Hydra's compose API + adadex.preflight.preflight, the checks run.py's
Hydra callback makes); a table of CLI cases checks the whole path (one stderr line, exit 2, no result,
no checkpoint) once per mechanism. Data files (references, demos) are checked on arrays built here, so
nothing depends on the shipped data's content.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hydra import compose
from warm_python import run_python

from adadex.config import ConfigError
from adadex.preflight import check_launcher, check_overrides, check_paths, preflight, result_variant
from adadex.run_config import num_envs, validate

ROOT = Path(__file__).resolve().parents[1]
CONF = ROOT / "conf"


def _preflight(overrides: list[str], tmp_path: Path | None = None, paths: bool = False) -> None:
    """What `python run.py <overrides>` checks before Hydra creates anything: the command line, then
    the composed config (resolution, schema, ranges) and, with `paths`, the output folders."""
    check_overrides(overrides)
    base = ["budget=smoke", "logger=none"]
    if tmp_path is not None:
        base += [f"results_dir={tmp_path}/results", f"runs_dir={tmp_path}/runs"]
    cfg = compose("config", overrides=base + overrides, return_hydra_config=True)
    preflight(cfg, overrides, paths=False)
    if paths:
        check_paths(cfg, str(cfg.hydra.run.dir))


# (overrides, a word the one-line message must contain)
REFUSED = [
    (["+algo.lrr=1"], "algo.lrr"),
    (["+lrr=1"], "lrr"),
    (["+budget.eval_num_envs=2"], "eval_num_envs"),  # the field is gone: adding it is an unknown key
    (["budget.eval_episodes=0"], "budget.eval_episodes"),
    (["budget.eval_episodes=-3"], "budget.eval_episodes"),
    (["eval.episodes=-1"], "eval.episodes"),
    (["eval.episodes=0"], "eval.episodes"),
    (["algo.actor_hidden=[0]"], "algo.actor_hidden"),
    (["algo.critic_hidden=[]"], "algo.critic_hidden"),
    (["algo.max_grad_norm=-1"], "algo.max_grad_norm"),
    (["algo.max_grad_norm=0"], "algo.max_grad_norm"),
    (["algo.entropy_coef=-5"], "algo.entropy_coef"),
    (["algo.critic_coef=-1"], "algo.critic_coef"),
    (["sim.num_envs=0"], "sim.num_envs"),
    (["budget.num_envs=0"], "budget.num_envs"),
    (["algo.collector=async", "sim.num_envs=2"], "one sub-env"),  # the smoke budget no longer hides sim.num_envs
    (["exp_name=../../../escape"], "exp_name"),
    (["sweep_name=a/b"], "sweep_name"),
    (["env.name=.."], "env.name"),
    (["~reward"], "deleting"),
    (["~env"], "deleting"),
    (["~exp_name"], "deleting"),
    (["~budget"], "deleting"),
    (["budget=-1"], "option name"),
    (["env=null"], "option name"),
    (["env.control_freq=0"], "env.control_freq"),
    (["seed=${oops}"], "oops"),
    (["env.task=${nope}"], "nope"),
    (["hydra/launcher=slurm_gpu"], "multirun"),  # a launcher does nothing without -m
    (["seed=0,1"], "-m"),
    (["curriculum.increment=0"], "curriculum.increment"),  # checked once, by CurriculumConfig
    (["curriculum.fixed_fraction=1.5"], "curriculum.fixed_fraction"),
    (["curriculum.zeta=1"], "curriculum.zeta"),
    (["budget.log_every=0"], "budget.log_every"),
    (["fail_at_step=-1"], "fail_at_step"),
    (["+exp=ours_warmstart", "+env.maniskill_id=PickCube-v1"], "algo.warmstart_episodes"),
    (["eval.checkpoint_episodes=0"], "eval.checkpoint_episodes"),
]


@pytest.mark.parametrize("overrides,needle", REFUSED, ids=[" ".join(o) for o, _ in REFUSED])
def test_refused_in_one_line(hydra_ctx, overrides, needle):
    with pytest.raises(ConfigError) as e:
        _preflight(overrides)
    msg = str(e.value)
    assert "\n" not in msg and needle in msg, msg


def test_explicit_sim_num_envs_wins_over_the_budget(hydra_ctx):
    cfg = compose("config", overrides=["budget=smoke", "sim.num_envs=3", "algo.num_minibatches=1"])
    validate(cfg)
    assert num_envs(cfg) == 3
    assert num_envs(compose("config", overrides=["budget=smoke"])) == 1
    assert "eval_num_envs" not in compose("config", overrides=["budget=smoke"]).budget


def test_curriculum_ranges_are_those_of_its_dataclass(hydra_ctx):
    # one validation each: CurriculumConfig's ranges (increment > 0, fixed_fraction in [0, 1])
    for ok in (["curriculum.increment=1.5"], ["curriculum.fixed_fraction=1.0"]):
        validate(compose("config", overrides=ok))


@pytest.mark.parametrize("where", ["runs", "results"])
def test_unwritable_folders(hydra_ctx, tmp_path, where):
    blocker = tmp_path / "a_file"
    blocker.write_text("x")
    key = "runs_dir" if where == "runs" else "results_dir"
    with pytest.raises(ConfigError, match="cannot write") as e:
        _preflight([f"{key}={blocker}/sub"], tmp_path, paths=True)
    assert "\n" not in str(e.value)
    with pytest.raises(ConfigError, match="cannot write"):
        _preflight(["runs_dir=/proc/x"], tmp_path, paths=True)


def test_slurm_launcher_off_a_cluster(hydra_ctx, tmp_path, monkeypatch):
    monkeypatch.setenv("PATH", str(tmp_path))  # no srun / sbatch here
    cfg = compose("config", overrides=["hydra/launcher=slurm_gpu"], return_hydra_config=True)
    with pytest.raises(ConfigError, match="SLURM") as e:
        check_launcher(cfg)
    assert "\n" not in str(e.value)
    check_launcher(compose("config", overrides=["hydra/launcher=submitit_local"], return_hydra_config=True))
    check_overrides(["hydra/launcher=slurm_gpu", "seed=0,1"], multirun=True)  # fine with -m


def test_result_variant_names():
    assert result_variant(["+exp=ours", "seed=1", "budget.total_steps=0"], ["seed", "budget.total_steps"]) == "budget.total_steps=0"
    assert result_variant(["+exp=ours", "seed=1"], ["exp", "seed"]) is None  # path keys only: the usual layout
    assert result_variant(["curriculum.zeta=0.5"], ["curriculum.zeta"]) == "curriculum.zeta=0.5"
    assert result_variant(["env.kwargs.x=../a"], ["env.kwargs.x"]).startswith("variant-")  # never a path


# ------------------------------------------------------------------------------------------ the CLI

CLI = [  # one case per mechanism: argv pre-check, Hydra callback (values, resolution, folders)
    (["+algo.lrr=1"], "algo.lrr"),
    (["budget.eval_episodes=0"], "budget.eval_episodes"),
    (["budget=-1"], "option name"),
    (["env=null"], "option name"),
    (["~reward"], "deleting"),
    (["seed=${oops}"], "oops"),
    (["exp_name=../../../escape"], "exp_name"),
    (["env.control_freq=0"], "env.control_freq"),
    (["runs_dir=/proc/x"], "cannot write"),
    (["results_dir={blocker}/r"], "results_dir"),  # found before training, not after it
    (["~reward", "seed=0,1", "-m"], "deleting"),  # -m after the overrides is honoured (then refused here)
    (["-m", "hydra/launcher=slurm_gpu"], "SLURM"),
]


def _cli(args: list[str], tmp_path: Path, env: dict | None = None) -> subprocess.CompletedProcess:
    cmd = [sys.executable, str(ROOT / "run.py"), "budget=smoke", "logger=none", f"results_dir={tmp_path}/results",
           f"runs_dir={tmp_path}/runs", *args]
    return run_python(cmd, cwd=ROOT, timeout=120, env=env)


def _lines(stderr: str) -> list[str]:
    return [ln for ln in stderr.splitlines() if ln.strip() and "WARNING" not in ln and "UserWarning" not in ln
            and not ln.startswith("  warnings.warn")]


@pytest.mark.parametrize("args,needle", CLI, ids=[" ".join(a) for a, _ in CLI])
def test_cli_one_line_exit_2(tmp_path, args, needle):
    blocker = tmp_path / "a_file"
    blocker.write_text("x")
    args = [a.replace("{blocker}", str(blocker)) for a in args]
    env = {**os.environ, "PATH": str(tmp_path)} if "hydra/launcher=slurm_gpu" in args else None
    r = _cli(args, tmp_path, env=env)
    lines = _lines(r.stderr)
    assert r.returncode == 2, r.stderr[-2000:]
    assert len(lines) == 1 and needle in lines[0] and lines[0].startswith("config error"), lines
    assert "Traceback" not in r.stderr
    assert not list(tmp_path.rglob("metrics.json")) and not list(tmp_path.rglob("checkpoint.pt"))  # nothing ran


# ------------------------------------------------------------------------------------------ references


def _reference(**change):
    from adadex.retarget.reference import RobotReference

    t = 4
    quat = np.array([1.0, 0.0, 0.0, 0.0])
    fields = dict(
        name="fixture", object_id="sugar", qpos=np.zeros((t, 17)),
        fingertip_rel_obj=np.tile(np.concatenate([[0.0, 0.0, 0.05], quat]), (t, 5, 1)),
        hand_base_pose=np.tile(np.concatenate([[-0.2, 0.0, 0.2], quat]), (t, 1)),
        object_pose=np.tile(np.concatenate([[0.0, 0.0, 0.05], quat]), (t, 1)),
        pregrasp_index=1, fingertip_err=np.zeros(t), ik_err_pos=np.zeros(t), ik_err_rot=np.zeros(t), fps=40.0,
    )
    for k, f in change.items():
        fields[k] = f(np.array(fields[k], dtype=np.float64) if not isinstance(fields[k], float) else fields[k])
    return RobotReference(**fields)


def _scale_quat(factor, arr):
    arr = arr.copy()
    arr[..., 3:] *= factor
    return arr


def _set(arr, idx, value):
    arr = arr.copy()
    arr[idx] = value
    return arr


BAD_REFERENCES = {
    "hand_base quaternion x3": ({"hand_base_pose": lambda a: _scale_quat(3.0, a)}, "hand_base_pose quaternion"),
    "zero fingertip quaternions": ({"fingertip_rel_obj": lambda a: _scale_quat(0.0, a)}, "fingertip_rel_obj quaternion"),
    "object quaternion x0.5": ({"object_pose": lambda a: _scale_quat(0.5, a)}, "object_pose quaternion"),
    "qpos 50 rad": ({"qpos": lambda a: _set(a, (2, 3), 50.0)}, "joint4"),
    "finger below its lower limit": ({"qpos": lambda a: _set(a, (0, 9), -0.2)}, "index_q1"),
    "fps 0": ({"fps": lambda v: 0.0}, "fps"),
    "fps nan": ({"fps": lambda v: float("nan")}, "fps"),
}


def test_reference_validate():
    from adadex.retarget.reference import ReferenceError, joint_limits

    assert joint_limits() is not None  # the URDF ships with mani-skill
    _reference()  # the fixture itself is valid
    _reference(qpos=lambda a: _set(a, (1, 9), -5e-4))  # within the tolerance of index_q1 >= 0
    for name, (change, needle) in BAD_REFERENCES.items():
        with pytest.raises(ReferenceError) as e:
            _reference(**change)
        assert needle in str(e.value) and "\n" not in str(e.value), (name, str(e.value))


def test_reference_file_with_bad_quaternion(tmp_path):
    from adadex.retarget.reference import ReferenceError, RobotReference

    ref = _reference()
    ref.save(tmp_path / "ok.npz")
    z = dict(np.load(tmp_path / "ok.npz"))
    z["hand_base_pose"] = _scale_quat(3.0, z["hand_base_pose"])
    np.savez(tmp_path / "bad.npz", **z)
    assert RobotReference.load(tmp_path / "ok.npz").num_frames == 4
    with pytest.raises(ReferenceError, match="not unit length"):
        RobotReference.load(tmp_path / "bad.npz")


# ------------------------------------------------------------------------------------------ demos


def _hand_keypoints(t: int = 5) -> np.ndarray:
    """[t, 21, 3] a right hand built here (wrist at the origin of its own frame: x toward the fingers,
    z toward the thumb / index side, y out of the palm), fingers curling toward +y as t grows, then
    turned and lifted into the table frame."""
    knuckles = {1: (0.03, 0.01, 0.03), 5: (0.09, 0.0, 0.025), 9: (0.095, 0.0, 0.005), 13: (0.09, 0.0, -0.015),
                17: (0.08, 0.0, -0.035)}
    out = np.zeros((t, 21, 3))
    for k in range(t):
        curl = 0.2 + 0.8 * k / max(1, t - 1)
        for base, mcp in knuckles.items():
            mcp = np.array(mcp)
            step = np.array([0.022, 0.0, 0.0]) if base != 1 else np.array([0.015, 0.0, 0.015])
            pts = [mcp]
            for _ in range(3):
                pts.append(pts[-1] + step + np.array([0.0, 0.012 * curl, 0.0]))
            out[k, base:base + 4] = pts
    c, s = np.cos(0.7), np.sin(0.7)
    rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]) @ np.array([[1, 0, 0], [0, 0, -1], [0, 1, 0]])
    return out @ rot.T + np.array([-0.1, 0.05, 0.15])


def _demo_arrays(mirror: bool) -> dict:
    kp = _hand_keypoints()
    t = kp.shape[0]
    obj = np.tile([0.0, 0.05, 0.05, 1.0, 0.0, 0.0, 0.0], (t, 1))
    if mirror:  # the left hand: the same demo reflected through the table's xz-plane
        kp = kp * np.array([1.0, -1.0, 1.0])
        obj[:, 1] *= -1
    return dict(name="fixture", object_id="sugar", keypoints=kp, wrist_quat=np.tile([1.0, 0, 0, 0], (t, 1)),
                object_pose=obj, fps=30.0, provenance={"source": "synthetic"})


def test_mirrored_demo_is_refused(tmp_path):
    from adadex.demos import DemoError, HumanDemo
    from adadex.demos.__main__ import main as demos_main

    HumanDemo(**_demo_arrays(mirror=False))
    with pytest.raises(DemoError, match="left") as e:
        HumanDemo(**_demo_arrays(mirror=True))
    assert "\n" not in str(e.value)
    d = _demo_arrays(mirror=True)
    np.savez(tmp_path / "left.npz", **{k: np.array(json.dumps(v) if k == "provenance" else v) for k, v in d.items()})
    with pytest.raises(DemoError, match="left"):
        HumanDemo.load(tmp_path / "left.npz")
    assert demos_main(["show", str(tmp_path / "left.npz")]) == 2


def test_demo_with_invalid_provenance_json(tmp_path, capsys):
    from adadex.demos.__main__ import main as demos_main

    d = _demo_arrays(mirror=False)
    arrays = {k: np.array(v) for k, v in d.items() if k != "provenance"}
    np.savez(tmp_path / "ok.npz", **arrays, provenance=np.array(json.dumps(d["provenance"])))
    np.savez(tmp_path / "bad.npz", **arrays, provenance=np.array("{not json"))
    np.savez(tmp_path / "list.npz", **arrays, provenance=np.array("[1, 2]"))
    assert demos_main(["show", str(tmp_path / "ok.npz")]) == 0
    capsys.readouterr()
    for name, needle in (("bad.npz", "provenance is not valid JSON"), ("list.npz", "provenance must be a JSON object")):
        assert demos_main(["show", str(tmp_path / name)]) == 2
        err = capsys.readouterr().err.strip()
        assert err.count("\n") == 0 and needle in err, err


def test_sigint_ends_a_run_with_one_line_and_a_resumable_checkpoint(tmp_path):
    """Ctrl-C mid-run: exit 130, one line naming the checkpoint the same command resumes from, no traceback."""
    import signal
    import subprocess
    import sys
    import time
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    cmd = [sys.executable, str(root / "run.py"), "+exp=ours", "env=mustard_pose1", "budget=smoke",
           "budget.total_steps=50000", "logger=none", f"results_dir={tmp_path}/results", f"runs_dir={tmp_path}/runs"]
    proc = subprocess.Popen(cmd, cwd=root, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 240
    while time.time() < deadline and not list((tmp_path / "runs").rglob("checkpoint.pt")):
        time.sleep(0.5)
    assert list((tmp_path / "runs").rglob("checkpoint.pt")), "no checkpoint within 240 s"
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=300)  # the exit is prompt; a loaded machine (CI beside runs) is slow
    assert proc.returncode == 130
    lines = [ln for ln in err.splitlines() if ln.strip() and "[torchrl]" not in ln and "mani_skill" not in ln]
    assert len(lines) == 1 and lines[0].startswith("[run] interrupted:") and "checkpoint.pt" in lines[0], err[-2000:]
    assert "Traceback" not in err


def test_truncated_checkpoint_names_the_file_and_the_fix(tmp_path):
    import types

    import torch
    from omegaconf import OmegaConf
    from torchrl.data import Bounded, Composite, Unbounded

    from adadex.config import PPOConf
    from adadex.rl.ppo import PPOTrainer, ResumeError

    spec = Bounded(low=-torch.ones(1, 2), high=torch.ones(1, 2), shape=(1, 2))
    env = types.SimpleNamespace(batch_size=torch.Size([1]), action_spec=spec,
                                observation_spec=Composite(observation=Unbounded(shape=(1, 3)), shape=(1,)))
    cfg = OmegaConf.create({"algo": OmegaConf.structured(PPOConf(actor_hidden=[8], critic_hidden=[8])),
                            "budget": {"rollout_steps": 16, "total_steps": 32}})
    tr = PPOTrainer(cfg, env, run_dir=tmp_path)
    tr.ckpt_path.write_bytes(b"PK\x03\x04 truncated")
    with pytest.raises(ResumeError) as e:
        tr.maybe_resume("auto")
    msg = str(e.value)
    assert str(tr.ckpt_path) in msg and "resume=false" in msg and "\n" not in msg
    # a checkpoint trained on a reference the env no longer ships (its file replaced; the run folder is the same)
    PPOTrainer(cfg, env, run_dir=tmp_path, reference_hash="a" * 16).save()
    assert PPOTrainer(cfg, env, run_dir=tmp_path, reference_hash="a" * 16).maybe_resume("auto")
    with pytest.raises(ResumeError, match="trained on reference a{16}, the env's is now b{16}"):
        PPOTrainer(cfg, env, run_dir=tmp_path, reference_hash="b" * 16).maybe_resume("auto")


def test_demos_generate_refuses_to_overwrite_what_it_did_not_write(tmp_path, capsys):
    """The audit's case: `demos generate --out` overwrote a folder holding a file tagged source: dexycb."""
    from adadex.demos import HumanDemo
    from adadex.demos.__main__ import main as demos_main

    d = _demo_arrays(mirror=False)
    d["provenance"] = {"source": "dexycb", "sequence": "fixture"}
    HumanDemo(**d).save(tmp_path / "sugar_pose1.npz")
    (tmp_path / "cracker_pose1.npz").write_bytes(b"not a demo")
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    assert demos_main(["generate", "--out", str(tmp_path), "sugar_pose1", "cracker_pose1"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "sugar_pose1.npz (dexycb)" in err and "cracker_pose1.npz (unreadable)" in err, err
    assert "--force" in err and {p.name: p.read_bytes() for p in tmp_path.iterdir()} == before
    assert demos_main(["generate", "--out", str(tmp_path), "sugar_pose1"]) == 2  # one foreign file is enough
    assert demos_main(["generate", "--out", str(tmp_path), "--force", "sugar_pose1"]) == 0
    assert HumanDemo.load(tmp_path / "sugar_pose1.npz").provenance["source"] == "synthetic"
    assert demos_main(["generate", "--out", str(tmp_path), "sugar_pose1"]) == 0  # its own file: rewritten freely


def test_one_frame_reference_is_refused(tmp_path):
    """The audit's case: a one-frame reference trained and exited 0. Now the file itself is refused, and
    run.py with it exits non-zero in one line."""
    import subprocess
    import sys

    from adadex.retarget.reference import ReferenceError, RobotReference

    ref = _reference()
    ref.save(tmp_path / "ok.npz")
    z = dict(np.load(tmp_path / "ok.npz"))
    for k in ("qpos", "fingertip_rel_obj", "hand_base_pose", "object_pose", "fingertip_err", "ik_err_pos", "ik_err_rot"):
        z[k] = z[k][:1]
    z["pregrasp_index"] = np.array(0)
    np.savez(tmp_path / "one.npz", **z)
    with pytest.raises(ReferenceError, match="at least 2 frames, got 1"):
        RobotReference.load(tmp_path / "one.npz")
    out = subprocess.run([sys.executable, "run.py", "+exp=ours", "env=sugar_pose2", "budget=smoke", "logger=none",
                          f"env.reference={tmp_path / 'one.npz'}", f"results_dir={tmp_path}/results",
                          f"runs_dir={tmp_path}/runs"], capture_output=True, text=True, timeout=300)
    assert out.returncode != 0, out.stdout[-1000:]
    lines = [ln for ln in out.stderr.splitlines() if "at least 2 frames" in ln]
    assert len(lines) == 1 and "Traceback" not in out.stderr, out.stderr[-2000:]
    assert not list((tmp_path / "results").rglob("metrics.json")) or \
        json.loads(next((tmp_path / "results").rglob("metrics.json")).read_text())["status"] == "failed"


def test_stale_kinematic_reference_is_refused(tmp_path, monkeypatch, hydra_ctx):
    """The audit's case: env.reference=v2 used the kept kinematic file after its demo changed (truncated)."""
    from hydra import compose

    from adadex.config import ConfigError
    from adadex.demos import HumanDemo
    from adadex.retarget import build
    from adadex.run_config import reference_source

    cfg = compose("config", overrides=["+exp=ours", "env=sugar_pose2", "env.reference=v2"])
    assert reference_source(cfg).endswith("references/sugar_pose2.npz")  # current: used as is
    demo = HumanDemo.load(build.demo_path("sugar_pose2"))
    short = HumanDemo(name=demo.name, object_id=demo.object_id, keypoints=demo.keypoints[:20],
                      wrist_quat=demo.wrist_quat[:20], object_pose=demo.object_pose[:20], fps=demo.fps,
                      provenance=demo.provenance)
    short.save(tmp_path / "sugar_pose2.npz")
    monkeypatch.setattr(build, "demo_path", lambda name: tmp_path / f"{name}.npz")
    with pytest.raises(ConfigError, match="built from another version of demo .*make references") as e:
        reference_source(cfg)
    assert "\n" not in str(e.value)


def test_full_disk_checkpoint_error_names_the_file_and_the_fix(tmp_path, monkeypatch):
    """The audit's case: a full disk surfaced as torch's `[enforce fail at inline_container.cc:672]`."""
    import torch

    from adadex.rl import checkpoint

    path = tmp_path / "run" / "checkpoint.pt"
    checkpoint.save_checkpoint(path, {"step": 1})
    good = path.read_bytes()

    def full(obj, f):
        Path(f).write_bytes(b"PK partial")
        raise RuntimeError("[enforce fail at inline_container.cc:672] . unexpected pos 64 vs 0")

    monkeypatch.setattr(torch, "save", full)
    with pytest.raises(checkpoint.CheckpointWriteError) as e:
        checkpoint.save_checkpoint(path, {"step": 2})
    msg = str(e.value)
    assert str(path) in msg and "MiB free" in msg and "resumes from the last checkpoint" in msg and "\n" not in msg
    assert path.read_bytes() == good and [p.name for p in path.parent.iterdir()] == ["checkpoint.pt"]


def test_a_swallowed_ctrl_c_still_ends_the_run():
    """A KeyboardInterrupt raised where Python swallows it (a finalizer) must not let a run go on: the
    handler records the request and the training loop checks it every batch (adadex.interrupt)."""
    import gc
    import os
    import signal

    from adadex import interrupt

    class Finalized:
        def __del__(self):
            os.kill(os.getpid(), signal.SIGINT)  # the signal lands inside a finalizer: swallowed there

    old = signal.getsignal(signal.SIGINT)
    interrupt.install()
    try:
        Finalized()
        gc.collect()  # "Exception ignored in ... __del__": the KeyboardInterrupt does not propagate
        with pytest.raises(KeyboardInterrupt):
            interrupt.check()
    finally:
        signal.signal(signal.SIGINT, old)
        interrupt._REQUESTED.clear()


def test_the_interrupt_line_names_each_algorithms_checkpoint(tmp_path):
    """run.py's Ctrl-C line finds the checkpoint of every algorithm that keeps one (PPO's and the edit policy's)."""
    import runpy

    from adadex.algos.edit_policy import CKPT_NAME as EDIT_POLICY_CKPT
    from adadex.rl.checkpoint import CKPT_NAME

    run = runpy.run_path(str(Path(__file__).resolve().parents[1] / "run.py"), run_name="run_module")
    assert set(run["CHECKPOINT_NAMES"]) == {CKPT_NAME, EDIT_POLICY_CKPT}
    assert run["resume_point"](tmp_path) == "had no checkpoint yet (starts over)"
    (tmp_path / EDIT_POLICY_CKPT).write_bytes(b"x")
    assert run["resume_point"](tmp_path) == f"resumes from its last checkpoint {tmp_path / EDIT_POLICY_CKPT}"
