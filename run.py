"""Hydra entry point: one run = train (PPO) + evaluate (test protocol) + write results.

The run itself is `adadex.train.train(cfg)` (the library entry point); this file composes the config
(Hydra, the pre-flight callback adadex.preflight.ComposedCallback), condenses Hydra's compose errors to one
line, passes each job its Hydra job folder and result variant, and turns failures into exit codes.

    python run.py +exp=ours env=sugar_pose2 seed=0
    python run.py -m +sweep=main_table budget=cpu [hydra/launcher=joblib]

Bad input (unknown key, wrong type, out-of-range value, `~` deletions, unwritable folders, a SLURM
launcher off a cluster, ...) prints one line and exits 2 before any training. A failed run records
metrics.json with status "failed" (a previous good result is kept; the failure then goes to
failed.json) and exits 1; inside a multirun the other jobs go on and the multirun exits 1 when any job
failed, whatever the launcher (basic, joblib, submitit).

Checkpoints go to Hydra's job folder: by default runs_dir/<sweep>/<exp>/<env>/seed_<k>/<budget>-<config hash>
(adadex.run_identity.run_key), so runs of different configs never share a checkpoint; the seed folder links
checkpoint.pt, config.yaml and `latest` to the last completed run.
"""

from __future__ import annotations

import io
import os
import re
import sys
from contextlib import redirect_stderr
from pathlib import Path

import hydra
from omegaconf import DictConfig, OmegaConf

from adadex import interrupt
from adadex.config import ConfigError, register_configs
from adadex.preflight import (
    COMPOSED,
    PREFLIGHT_ERROR,
    SWEPT_KEYS_ENV,
    check_overrides,
    parse_overrides,
    result_variant,
    swept_keys,
)

register_configs()

_FAILED_JOBS: list[str] = []
_SWEEP_RETURNS: list = []  # what Hydra's sweeper returned (JobReturns, also from joblib / submitit workers)
_JOB_STARTED = COMPOSED  # set once the config composed and passed the pre-flight (callback) or a job runs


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


# The checkpoint file each algorithm resumes from (adadex.rl.checkpoint.CKPT_NAME for PPO, the edit policy's own);
# the edit search keeps none.
CHECKPOINT_NAMES = ("checkpoint.pt", "edit_policy.pt")


def resume_point(run_dir: Path) -> str:
    """Where an interrupted run goes on: its last checkpoint in `run_dir`, or from the start."""
    found = [run_dir / n for n in CHECKPOINT_NAMES if (run_dir / n).is_file()]
    return f"resumes from its last checkpoint {found[0]}" if found else "had no checkpoint yet (starts over)"


def run_job(cfg: DictConfig) -> dict:
    """One Hydra job: adadex.train.train with Hydra's job folder and result variant. A bad config of a
    single run prints one line and exits 2 (nothing recorded); a failed single run exits 1; a multirun
    job records either and returns its metrics (the multirun exits 1 at the end)."""
    from adadex.train import train

    multirun = _is_multirun()
    run_dir = _run_dir(cfg)
    try:
        metrics = train(cfg, run_dir=run_dir, variant=_variant(cfg), record_config_errors=multirun)
    except ConfigError as exc:
        print(f"config error: {exc}", file=sys.stderr, flush=True)
        sys.exit(2)
    except KeyboardInterrupt:  # Ctrl-C: one line, and the last checkpoint (atomic) is where the run resumes
        print(f"[run] interrupted: the same command (resume=auto) {resume_point(run_dir)}", file=sys.stderr, flush=True)
        sys.exit(130)
    if metrics.get("status") != "ok":
        _FAILED_JOBS.append(metrics["error"])
        if not multirun:
            sys.exit(1)
    return metrics


@hydra.main(version_base="1.3", config_path="conf", config_name="config")
def main(cfg: DictConfig) -> dict:
    _JOB_STARTED[0] = True
    return run_job(cfg)  # the sweeper hands it back to cli() (joblib / submitit: pickled from the worker)


_EXC_LINE = re.compile(r"^(?:[A-Za-z_]\w*\.)*([A-Za-z_]\w*(?:Error|Exception|Exit|Interrupt|Warning)): ?(.*)$")


def _compose_error_line(text: str) -> str:
    """Reduce Hydra's compose/override error report to its one informative line.

    Read from text because Hydra offers no hook for a failed compose: hydra._internal.utils.run_and_report
    writes the exception (and its OmegaConf cause) to stderr and exits 1 before any callback exists."""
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
    submitit workers whose in-process failure list is not ours (Hydra's own main discards them).

    A wrapper because Hydra offers no hook that sees them in the parent process: on_multirun_end gets no
    job returns (Hydra 1.3) and on_job_end runs inside each worker under the joblib / submitit launchers."""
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
    interrupt.install()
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
