"""Hydra entry point: one run = train (PPO) + evaluate (test protocol) + write results.

    python run.py +exp=ours env=sugar_pose2 seed=0
    python run.py -m +sweep=main_table budget=cpu [hydra/launcher=joblib]

Bad input (unknown key, wrong type, out-of-range value, `~` deletions, unwritable folders, a SLURM
launcher off a cluster, ...) prints one line and exits 2 before any training. A failed run records
metrics.json with status "failed" (a previous good result is kept; the failure then goes to
failed.json) and exits 1; inside a multirun the other jobs go on and the multirun exits 1 when any job
failed, whatever the launcher (basic, joblib, submitit).

Checkpoints go to Hydra's job folder: by default runs_dir/<sweep>/<exp>/<env>/seed_<k>/<budget>-<config hash>
(adadex.config.run_key), so runs of different configs never share a checkpoint; the seed folder links
checkpoint.pt, config.yaml and `latest` to the last completed run.
"""

from __future__ import annotations

import io
import os
import re
import sys
import time
import traceback
from contextlib import redirect_stderr
from pathlib import Path

import hydra
from omegaconf import DictConfig, OmegaConf

from adadex.config import (
    COMPOSED,
    PREFLIGHT_ERROR,
    SWEPT_KEYS_ENV,
    ConfigError,
    check_overrides,
    check_paths,
    config_hash,
    curriculum_config,
    learner_device,
    num_envs,
    parse_overrides,
    reference_source,
    register_configs,
    result_variant,
    sim_backend,
    swept_keys,
    validate,
)

register_configs()

_FAILED_JOBS: list[str] = []
_SWEEP_RETURNS: list = []  # what Hydra's sweeper returned (JobReturns, also from joblib / submitit workers)
_JOB_STARTED = COMPOSED  # set once the config composed and passed the pre-flight (callback) or a job runs


def _one_line(exc: BaseException) -> str:
    msg = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {msg[0] if msg else ''}".strip()


def _is_multirun() -> bool:
    try:
        from hydra.core.hydra_config import HydraConfig
        from hydra.types import RunMode

        return HydraConfig.get().mode == RunMode.MULTIRUN
    except Exception:  # noqa: BLE001
        return False


def _run_dir(cfg: DictConfig) -> Path:
    """Hydra's job folder (hydra.run.dir, or hydra.sweep.dir/subdir in a multirun), else cfg.run_dir."""
    try:
        from hydra.core.hydra_config import HydraConfig

        return Path(HydraConfig.get().runtime.output_dir)
    except Exception:  # noqa: BLE001 - called without Hydra (in-process use)
        return Path(cfg.run_dir)


def _variant(cfg: DictConfig) -> str | None:
    """Result sub-folder of a multirun job when the sweep varies more than the path keys."""
    if not _is_multirun():
        return None
    from hydra.core.hydra_config import HydraConfig

    hc = HydraConfig.get()
    swept = (os.environ.get(SWEPT_KEYS_ENV) or "").split()
    for k, v in (OmegaConf.select(hc, "sweeper.params", default=None) or {}).items():
        o = parse_overrides([f"{k}={v}"])[0]
        if o.is_sweep_override():
            swept.append(o.key_or_group)
    return result_variant([str(x) for x in OmegaConf.to_container(hc.overrides.task, resolve=False)], swept)


def _publish_latest(cfg: DictConfig, run_dir: Path) -> None:
    """In the default layout, point <seed folder>/{checkpoint.pt, config.yaml, latest} at this run
    (relative symlinks; copies where links fail), so consumers of <sweep>/<exp>/<env>/seed_<k>/checkpoint.pt
    (the skill library, load_policy) find the last completed run."""
    seed_dir = Path(str(cfg.runs_dir)) / str(cfg.sweep_name) / str(cfg.exp_name) / str(cfg.env.name) / f"seed_{cfg.seed}"
    try:
        if run_dir.parent.resolve() != seed_dir.resolve():
            return
        for name in ("checkpoint.pt", "config.yaml", "latest"):
            src = run_dir if name == "latest" else run_dir / name
            if not src.exists():
                continue
            tmp = seed_dir / f".{name}.{os.getpid()}.tmp"
            if tmp.is_symlink() or tmp.exists():
                tmp.unlink()
            try:
                os.symlink(run_dir.name if name == "latest" else f"{run_dir.name}/{name}", tmp)
            except OSError:
                if name == "latest":
                    continue
                import shutil

                shutil.copy2(src, tmp)
            os.replace(tmp, seed_dir / name)
    except OSError as e:  # the run itself is complete; only the convenience links are missing
        print(f"[run] note: could not link the latest run in {seed_dir}: {e}", file=sys.stderr, flush=True)


class RunDirBusy(RuntimeError):
    pass


def _lock_run_dir(run_dir: Path):
    """Hold an exclusive lock on <run_dir>/.lock for the whole job: two runs of one config (the same
    keyed run dir, e.g. a sweep over resume / logger / fail_at_step, which the key leaves out) must not
    write one checkpoint at the same time. The lock dies with the process."""
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX
        return None
    run_dir.mkdir(parents=True, exist_ok=True)
    f = open(run_dir / ".lock", "a+")  # noqa: SIM115 - held open for the job's lifetime
    try:
        fcntl.flock(f.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        f.close()
        raise RunDirBusy(f"run dir {run_dir} is in use by another run of the same config; wait for it "
                         "or give this one its own folder (hydra.run.dir=...)") from None
    return f


def _env_kwargs(cfg: DictConfig) -> dict:
    kwargs = OmegaConf.to_container(cfg.env.kwargs, resolve=True)
    if not cfg.env.maniskill_id:  # the AdaDex task knows the NaN policy; built-in ManiSkill envs do not
        kwargs.setdefault("nan_policy", cfg.env.nan_policy)
        src = reference_source(cfg)
        if src is not None:
            if kwargs.get("reference") not in (None, src):
                raise ConfigError("set the reference file once: env.reference or env.kwargs.reference, not both")
            kwargs["reference"] = src
    return kwargs


def _reference_info(cfg: DictConfig) -> dict:
    """reference_hash (DESIGN.md section 7): content hash of the reference file the env loads (shipped or
    env.reference), its retarget version, and the hash after a searched edit when env.kwargs.reference_edit
    applies one. None for a built-in ManiSkill env, which has no reference."""
    if cfg.env.maniskill_id:
        return {"reference_hash": None}
    from adadex.envs.tasks import resolve_task

    src = reference_source(cfg) or OmegaConf.select(cfg, "env.kwargs.reference", default=None)
    ref = resolve_task(cfg.env.task, src)[1]
    from adadex.rl.results import repo_relative

    info = {"reference_hash": ref.content_hash(), "reference_version": ref.provenance.get("retarget_version"),
            "reference_file": repo_relative(src) if src else "shipped"}
    spec = OmegaConf.select(cfg, "env.kwargs.reference_edit", default=None)
    if spec:
        from adadex.retarget.edit import edit_reference, load_edit

        spec = OmegaConf.to_container(spec, resolve=True) if not isinstance(spec, str) else spec
        info["edited_reference_hash"] = edit_reference(ref, load_edit(spec)[0]).content_hash()
    return info


def run_job(cfg: DictConfig) -> dict:
    """Train + evaluate + write results for one (exp, env, seed). Returns the metrics dict."""
    import torch

    from adadex.curriculum import Curriculum
    from adadex.rl.evaluate import evaluate
    from adadex.rl.logging import RunLogger
    from adadex.rl.ppo import PPOTrainer, seed_everything
    from adadex.rl.results import (
        dirty_tree_refusal,
        git_commit,
        is_dirty,
        machine,
        result_dir,
        versions,
        write_failure,
        write_results,
    )
    from adadex.rl.torchrl_env import env_factory

    t0 = time.time()
    out_dir: Path | None = None
    base: dict = {}
    env = None
    lock = None
    try:
        commit = git_commit()
        refusal = dirty_tree_refusal(str(cfg.results_dir), bool(cfg.get("allow_dirty", False)), commit)
        if refusal:  # before anything is written: a refused run records nothing
            raise ConfigError(refusal)
        base = {
            "exp": cfg.exp_name, "env": cfg.env.name, "seed": int(cfg.seed), "budget": cfg.budget.name,
            "sweep": cfg.sweep_name, "git_commit": commit, "machine": machine(), "versions": versions(),
        }
        if is_dirty(commit):
            base["allow_dirty"] = bool(cfg.get("allow_dirty", False))
        variant = _variant(cfg)
        try:  # a name that would leave results_dir is refused by validate() below; record nothing then
            out_dir = result_dir(cfg.results_dir, cfg.sweep_name, cfg.exp_name, cfg.env.name, cfg.seed, variant)
        except ValueError:
            out_dir = None
        base["variant"] = variant
        base["config_hash"] = config_hash(cfg)
        validate(cfg)
        run_dir = _run_dir(cfg)
        base["run_dir"] = str(run_dir)
        check_paths(cfg, run_dir)  # before any training: an unwritable folder is found now, not after
        base.update(_reference_info(cfg))
        config_text = OmegaConf.to_yaml(cfg, resolve=True)  # written beside metrics.json
        lock = _lock_run_dir(run_dir)
        backend = sim_backend(cfg)
        device = learner_device(cfg)
        n = num_envs(cfg)
        if device == "cpu":
            torch.set_num_threads(1)
        seed_everything(int(cfg.seed))
        if cfg.algo.name == "edit_search":  # beyond the paper: no PPO, a CEM over one reference edit
            from adadex.rl.edit_search import run_edit_search

            found, rows = run_edit_search(cfg, run_dir, env_kwargs=_env_kwargs(cfg), config_hash=base["config_hash"])
            metrics = {**base, **found}
            write_results(out_dir, metrics, rows, config=config_text)
            (out_dir / "failed.json").unlink(missing_ok=True)
            _publish_latest(cfg, run_dir)
            print(f"[run] {cfg.exp_name}/{cfg.env.name}/seed_{cfg.seed}: test_success_rate={metrics['test_success_rate']:.3f} "
                  f"steps={metrics['total_steps']} first_success={metrics['first_success_step']} -> {out_dir}", flush=True)
            return metrics
        edit_spec = _env_kwargs(cfg).get("reference_edit")
        if edit_spec:  # a searched reference edit: its search steps count toward this variant's budget
            from adadex.retarget.edit import load_edit

            info = load_edit(edit_spec)[1]
            base["pretrain_steps"], base["pretrain_first_success_step"] = info["steps"], info["first_success_step"]
        make_env = env_factory(cfg, int(cfg.seed), env_kwargs=_env_kwargs(cfg))
        env = make_env()
        trainer = PPOTrainer(cfg, env, run_dir, device=device, config_hash=base["config_hash"], env_factory=make_env)
        trainer.curriculum = Curriculum(curriculum_config(cfg), trainer.total_steps)
        trainer.maybe_resume(cfg.resume)
        run_dir.mkdir(parents=True, exist_ok=True)
        OmegaConf.save(cfg, run_dir / "config.yaml", resolve=True)
        logger = RunLogger(run_dir / "tb", tensorboard=cfg.logger.tensorboard, progress_bar=cfg.logger.progress_bar,
                           total=trainer.total_steps, initial=trainer.global_step,
                           desc=f"{cfg.exp_name}/{cfg.env.name}/seed_{cfg.seed}")
        try:
            res = trainer.train(logger)
            t_eval = time.time()
            episodes = cfg.eval.episodes if cfg.eval.episodes is not None else cfg.budget.eval_episodes
            trace: list[dict] = []
            test = evaluate(env, trainer.actor, int(episodes), float(cfg.eval.sigma),
                            deterministic=cfg.eval.deterministic, seed=int(cfg.seed) + 1_000_003, trace=trace)
            eval_s = time.time() - t_eval
            logger.scalars(res.total_steps, {f"test/{k}": v for k, v in test.items()})
        finally:
            logger.close()
        metrics = {
            **base, "status": "ok", "total_steps": res.total_steps, **test,
            "wall_clock_s": res.train_wall_s + eval_s, "train_wall_s": res.train_wall_s, "eval_wall_s": eval_s,
            "frames_per_s": res.frames_per_s, "env_frames_per_s": res.env_frames_per_s,
            "final_sigma": res.sigma, "sigma_full_step": res.sigma_full_step, "iterations": res.iterations,
            "resumed_from": res.resumed_from, "num_envs": n, "sim_backend": backend,
            "reward_kind": cfg.reward.kind, "curriculum_mode": cfg.curriculum.mode,
            "eval_sigma": float(cfg.eval.sigma), "run_dir": str(run_dir),
        }
        write_results(out_dir, metrics, res.curve, trace=trace, config=config_text)
        (out_dir / "failed.json").unlink(missing_ok=True)
        _publish_latest(cfg, run_dir)
        print(f"[run] {cfg.exp_name}/{cfg.env.name}/seed_{cfg.seed}: test_success_rate={metrics['test_success_rate']:.3f} "
              f"steps={res.total_steps} wall={metrics['wall_clock_s']:.1f}s -> {out_dir}", flush=True)
        return metrics
    except Exception as exc:  # noqa: BLE001 - recorded, reported in one line
        line = _one_line(exc)
        if isinstance(exc, ConfigError):
            line = f"config error: {exc}"
            if not _is_multirun():  # a single run with a bad config is no run: nothing goes to results/
                print(line, file=sys.stderr, flush=True)
                sys.exit(2)
        metrics = {**base, "status": "failed", "error": line, "total_steps": 0, "test_success_rate": None,
                   "test_episodes": 0, "wall_clock_s": time.time() - t0}
        metrics.setdefault("config_hash", "unknown")
        metrics.setdefault("reference_hash", None)
        where = None
        if out_dir is not None:
            try:
                where = write_failure(out_dir, metrics)
            except Exception:  # noqa: BLE001
                where = None
        if os.environ.get("ADADEX_TRACEBACK"):
            traceback.print_exc()
        name = "/".join(str(OmegaConf.select(cfg, k, default="?", throw_on_resolution_failure=False))
                        for k in ("exp_name", "env.name"))
        print(f"[run] FAILED {name}/seed_{OmegaConf.select(cfg, 'seed', default='?', throw_on_resolution_failure=False)}: "
              f"{line} (recorded in {where})", file=sys.stderr, flush=True)
        _FAILED_JOBS.append(line)
        if not _is_multirun():
            sys.exit(1)
        return metrics
    finally:
        if env is not None:
            try:
                env.close()
            except Exception:  # noqa: BLE001
                pass
        if lock is not None:
            lock.close()


@hydra.main(version_base="1.3", config_path="conf", config_name="config")
def main(cfg: DictConfig) -> dict:
    _JOB_STARTED[0] = True
    return run_job(cfg)  # the sweeper hands it back to cli() (joblib / submitit: pickled from the worker)


_EXC_LINE = re.compile(r"^(?:[A-Za-z_]\w*\.)*([A-Za-z_]\w*(?:Error|Exception|Exit|Interrupt|Warning)): ?(.*)$")


def _compose_error_line(text: str) -> str:
    """Reduce Hydra's compose/override error report to its one informative line."""
    lines = [ln.strip() for ln in text.splitlines() if ln.strip()]
    if any(ln.startswith("Traceback") for ln in lines):  # an exception: its own line, not the code lines above it
        exc = [m for m in (_EXC_LINE.match(ln) for ln in lines) if m]
        key = next((ln for ln in lines if ln.startswith("full_key:")), "")
        if exc:
            name, msg = exc[-1].group(1), exc[-1].group(2)
            return f"config error: {name}: {msg}" + (f" ({key})" if key else "")
    lines = [ln for ln in lines if not ln.startswith("Set the environment variable HYDRA_FULL_ERROR")
             and not ln.startswith("Traceback") and not ln.startswith("File ") and not ln.startswith("full_key")
             and not ln.startswith("object_type") and not ln.startswith("reference_type")]
    if not lines:
        return "config error"
    first = re.sub(r"\s+", " ", lines[0])
    if first.startswith("usage:"):  # argparse: its error line is the last one
        err = next((ln for ln in reversed(lines) if ": error:" in ln), first)
        return f"config error: {err.split(': error:', 1)[-1].strip()} (python run.py [-m] [--cfg job] key=value ...)"
    if any(ln.startswith("Available options") for ln in lines):  # a missing group option: name them
        start = next(i for i, ln in enumerate(lines) if ln.startswith("Available options")) + 1
        options = []
        for ln in lines[start:]:
            if not re.fullmatch(r"[\w.\-]+", ln):
                break
            options.append(ln)
        return f"config error: {first} (available: {', '.join(options)})"
    detail = next((ln for ln in lines[1:] if ln != first), "")
    return f"config error: {first}" + (f" ({detail})" if detail and len(first) < 60 else "")


_NO_PRECHECK = ("-h", "--help", "-hh", "--hydra-help", "--version", "-i", "--info", "-sc", "--shell-completion")


def _hydra_args(argv: list[str]):
    """Hydra's own argparse result for argv, or None when it would not parse (Hydra then reports it)."""
    if any(a in _NO_PRECHECK or a.startswith(("--info=", "--shell-completion=")) for a in argv):
        return None
    from hydra._internal.utils import get_args_parser

    try:
        with redirect_stderr(io.StringIO()):
            return get_args_parser().parse_args(argv)
    except SystemExit:
        return None


def _multirun_flag_first(argv: list[str]) -> list[str]:
    """`python run.py a=1 -m b=2` is refused by argparse (options after the overrides): move -m first."""
    flags = [a for a in argv if a in ("-m", "--multirun")]
    return flags + [a for a in argv if a not in ("-m", "--multirun")] if flags else argv


def _capture_sweep_returns() -> None:
    """Keep what Hydra's sweeper returns: the JobReturns of every launcher, also those from joblib and
    submitit workers whose in-process failure list is not ours (Hydra's own main discards them)."""
    from hydra._internal.hydra import Hydra

    if getattr(Hydra.multirun, "_adadex_capture", False):
        return
    original = Hydra.multirun

    def multirun(self, *args, **kwargs):
        ret = original(self, *args, **kwargs)
        _SWEEP_RETURNS.append(ret)
        return ret

    multirun._adadex_capture = True  # type: ignore[attr-defined]
    Hydra.multirun = multirun  # type: ignore[method-assign]


def _sweep_failures() -> tuple[int, int]:
    """(failed, total) over the captured JobReturns."""
    from hydra.core.utils import JobStatus

    failed = total = 0
    stack = list(_SWEEP_RETURNS)
    while stack:
        r = stack.pop()
        if isinstance(r, (list, tuple)):
            stack.extend(r)
            continue
        if not hasattr(r, "status"):
            continue
        total += 1
        if r.status != JobStatus.COMPLETED:
            failed += 1
        elif isinstance(r._return_value, dict) and r._return_value.get("status") != "ok":
            failed += 1
    return failed, total


def cli() -> int:
    """Run Hydra; bad input (before any job starts) becomes one line and exit code 2. A multirun exits 1
    when any job failed."""
    argv = _multirun_flag_first(sys.argv[1:])
    sys.argv = [sys.argv[0], *argv]
    args = _hydra_args(argv)
    if args is not None:
        try:
            check_overrides(list(args.overrides), multirun=bool(args.multirun))
            if args.multirun:  # the jobs learn which keys the command line sweeps (result variants)
                keys = " ".join(dict.fromkeys(swept_keys(list(args.overrides))))
                os.environ[SWEPT_KEYS_ENV] = keys  # basic launcher, and workers that inherit the environment
                if keys:  # and through Hydra's job env_set, which every launcher applies in the job itself
                    sys.argv.append(f"+hydra.job.env_set.{SWEPT_KEYS_ENV}='{keys}'")
        except ConfigError as e:
            print(f"config error: {e}", file=sys.stderr)
            return 2
        if args.multirun:
            _capture_sweep_returns()
    buf = io.StringIO()

    class _Tee(io.TextIOBase):
        """Pass stderr through once a job has started; before that, hold it to condense errors."""

        def write(self, s: str) -> int:  # type: ignore[override]
            if _JOB_STARTED[0]:
                return sys.__stderr__.write(s)
            return buf.write(s)

        def flush(self) -> None:
            sys.__stderr__.flush()

    try:
        with redirect_stderr(_Tee()):
            main()
    except SystemExit as e:
        code = e.code if isinstance(e.code, int) else (0 if e.code is None else 1)
        if PREFLIGHT_ERROR[0]:
            print(PREFLIGHT_ERROR[0], file=sys.stderr)
            return 2
        if code and not _JOB_STARTED[0]:
            print(_compose_error_line(buf.getvalue()), file=sys.stderr)
            return 2
        if buf.getvalue():
            sys.__stderr__.write(buf.getvalue())
        return code
    if buf.getvalue():
        sys.__stderr__.write(buf.getvalue())
    if _SWEEP_RETURNS:
        failed, total = _sweep_failures()
        if failed:
            print(f"[run] multirun: {failed} of {total} jobs failed (each recorded in its result folder)",
                  file=sys.stderr, flush=True)
        return 1 if failed or _FAILED_JOBS else 0
    return 1 if _FAILED_JOBS else 0


if __name__ == "__main__":
    sys.exit(cli())
