"""`run_python(cmd, ...)`: subprocess.run([sys.executable, ...], capture_output=True, text=True) for the project's
own CLIs, in a child forked from a server that has already imported torch, ManiSkill, TorchRL and Hydra
(multiprocessing's forkserver with preload). The child is still its own process, started fresh for every call: its
own cwd, environment, argv, exit code and output, atexit handlers run at its end; only the ~5 s of imports per call
are paid once per test worker.

Where that would not be the same as a fresh interpreter it falls back to subprocess.run: a script or module outside
this checkout (a copied tree must import its own code, not the preloaded one), Python options (`-c`, `-X`, ...), a
caller-given environment (the preloaded libraries read theirs at import), or Hydra's joblib launcher (its loky
workers hung when their parent was such a fork)."""

from __future__ import annotations

import atexit
import multiprocessing
import os
import runpy
import subprocess
import sys
import tempfile
import traceback
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PRELOAD = ["torch", "tensordict", "torchrl.data", "hydra", "pandas", "adadex.train", "adadex.envs.grasp_env"]
_CTX = None


def _context():
    global _CTX
    if _CTX is None:
        _CTX = multiprocessing.get_context("forkserver")
        _CTX.set_forkserver_preload(PRELOAD)
    return _CTX


def _child(args: list[str], cwd: str, env: dict, out_path: str, err_path: str) -> None:
    """In the forked child: become `python *args` run in cwd, then exit with its code."""
    os.chdir(cwd)
    os.environ.clear()
    os.environ.update(env)
    for fd, path, mode in ((0, os.devnull, os.O_RDONLY), (1, out_path, os.O_WRONLY), (2, err_path, os.O_WRONLY)):
        new = os.open(path, mode)
        os.dup2(new, fd)
        os.close(new)
    sys.stdin = sys.__stdin__ = open(0, closefd=False)
    sys.stdout = sys.__stdout__ = open(1, "w", closefd=False, buffering=1)
    sys.stderr = sys.__stderr__ = open(2, "w", closefd=False, buffering=1)
    code = 0
    try:
        if args[0] == "-m":
            sys.argv = [args[1], *args[2:]]
            sys.path.insert(0, cwd)
            runpy.run_module(args[1], run_name="__main__", alter_sys=True)
        else:
            sys.argv = list(args)
            sys.path.insert(0, str(Path(args[0]).resolve().parent))
            runpy.run_path(args[0], run_name="__main__")
    except SystemExit as e:
        if e.code is None:
            code = 0
        elif isinstance(e.code, int):
            code = e.code
        else:
            print(e.code, file=sys.stderr)
            code = 1
    except BaseException:  # noqa: BLE001 - an uncaught exception: the interpreter's traceback and exit 1
        traceback.print_exc()
        code = 1
    try:
        atexit._run_exitfuncs()
    finally:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)


def _forkable(args: list[str], cwd: Path) -> bool:
    """Whether a preloaded fork runs `python *args` in cwd as a fresh interpreter would."""
    if cwd.resolve() != ROOT or not args or "hydra/launcher=joblib" in args:
        return False
    if args[0] == "-m":
        return len(args) > 1 and args[1].split(".")[0] == "adadex"
    script = (cwd / args[0]).resolve()
    return not args[0].startswith("-") and script.suffix == ".py" and script.is_file() and script.is_relative_to(ROOT)


def run_python(cmd: list, *, cwd: Path | str | None = None, timeout: float | None = None, env: dict | None = None
               ) -> subprocess.CompletedProcess:
    """subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, timeout=timeout, env=env) for a cmd that starts
    with sys.executable: from a preloaded fork where that is the same (see the module docstring)."""
    cmd = [str(c) for c in cmd]
    cwd = Path(cwd) if cwd is not None else Path.cwd()
    if cmd[0] != sys.executable or env is not None or not _forkable(cmd[1:], cwd):
        return subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, timeout=timeout, env=env)
    with tempfile.TemporaryDirectory(prefix="warm_python_") as tmp:
        out, err = Path(tmp, "stdout"), Path(tmp, "stderr")
        out.touch()
        err.touch()
        p = _context().Process(target=_child, args=(cmd[1:], str(cwd), dict(os.environ), str(out), str(err)))
        p.start()
        p.join(timeout)
        if p.exitcode is None:
            p.kill()
            p.join()
            raise subprocess.TimeoutExpired(cmd, timeout, out.read_text(errors="replace"), err.read_text(errors="replace"))
        return subprocess.CompletedProcess(cmd, p.exitcode, out.read_text(errors="replace"), err.read_text(errors="replace"))
