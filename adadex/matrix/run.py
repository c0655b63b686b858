"""The matrix's sitting: the plan's missing cells run `--jobs` at a time while their estimated time fits, each
interrupted at the end of the time so that the next sitting resumes it (adadex.matrix: the whole story)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from adadex.matrix.plan import LOG_DIR, Cell, Plan, duration, load_paces
from adadex.provenance import REPO_ROOT

INTERRUPT_GRACE_S = 180.0  # after SIGINT, time a run gets to exit (130) before SIGTERM, then SIGKILL 30 s later
POLL_S = 1.0


@dataclass
class _Running:
    cell: Cell
    proc: subprocess.Popen
    started: float
    log: Path
    offset: int  # where this sitting's part of the log starts
    interrupted: bool = False


def _log_path(plan: Plan, cell: Cell) -> Path:
    return plan.runs_dir / LOG_DIR / cell.sweep / cell.exp / cell.env / f"seed_{cell.seed}.log"


def _start(plan: Plan, cell: Cell, command: Callable[[Cell], list[str]]) -> _Running:
    log = _log_path(plan, cell)
    log.parent.mkdir(parents=True, exist_ok=True)
    cmd = command(cell)
    with log.open("a") as fh:
        offset = fh.tell()
        fh.write(f"\n# {time.strftime('%Y-%m-%d %H:%M:%S')} make matrix: {' '.join(cmd)}\n")
        fh.flush()
        # its own session: a Ctrl-C in the terminal reaches make matrix, which passes SIGINT on to the run's group
        proc = subprocess.Popen(cmd, cwd=REPO_ROOT, stdout=fh, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                start_new_session=True)
    return _Running(cell, proc, time.time(), log, offset)


def _signal(r: _Running, sig: int) -> None:
    try:
        os.killpg(r.proc.pid, sig)
    except (ProcessLookupError, PermissionError):
        pass


def _log_line(r: _Running, *patterns: str) -> str:
    """The last line of this sitting's log of `r` holding the first pattern found (any line when none does)."""
    try:
        with r.log.open("rb") as fh:
            fh.seek(r.offset)
            text = fh.read().decode(errors="replace")
    except OSError:
        return ""
    lines = [ln.strip() for ln in text.splitlines() if ln.strip() and not ln.startswith("# ")]
    for pat in patterns:
        hits = [ln for ln in lines if pat in ln]
        if hits:
            return hits[-1][:300]
    return lines[-1][:300] if lines else ""


def _outcome(plan: Plan, r: _Running) -> tuple[str, str]:
    """("finished" | "interrupted" | "failed", the line to print) of an ended run."""
    c, rc, wall = r.cell, r.proc.returncode, time.time() - r.started
    if rc == 0:
        try:
            m = json.loads((plan.results_dir / c.sweep / c.exp / c.env / f"seed_{c.seed}" / "metrics.json").read_text())
            held = m.get("test_held_rate")
            got = f"test_success_rate={m.get('test_success_rate')}" + (f" test_held_rate={held}" if held is not None else "")
        except (OSError, ValueError):
            got = "no metrics.json"
        return "finished", f"[matrix] finished {c.name} in {duration(wall)}: {got}"
    if r.interrupted and rc in (130, -signal.SIGINT, -signal.SIGTERM, -signal.SIGKILL):
        said = _log_line(r, "[run] interrupted")
        said = said if said.startswith("[run] interrupted") else "the next make matrix resumes it from its last checkpoint"
        return "interrupted", f"[matrix] interrupted {c.name} after {duration(wall)} (exit {rc}): {said}"
    why = _log_line(r, "[run] FAILED", "config error", "Error")
    return "failed", f"[matrix] FAILED {c.name} (exit {rc}) after {duration(wall)}: {why} (log {r.log})"


def run_plan(plan: Plan, hours: float, jobs: int, command: Callable[[Cell], list[str]] | None = None,
             clock_start: float | None = None, out=None) -> int:
    """Run plan.todo in order, `jobs` at a time, within `hours` of wall clock from `clock_start` (see the module
    docstring). A cell starts when its estimate fits in the time left, when it has no estimate yet, or (project
    choice) when it is longer than a whole sitting and one checkpoint interval fits: such a cell advances only by
    sittings. Returns 0 when every started cell finished or was stopped by the clock, 1 when one failed, 130 on
    Ctrl-C."""
    out = out or sys.stdout
    command = command or Cell.command
    t0 = time.time() if clock_start is None else clock_start
    deadline = t0 + hours * 3600.0
    queue = list(plan.todo)
    running: list[_Running] = []
    counts = {"finished": 0, "failed": 0, "interrupted": 0}

    def say(line: str) -> None:
        print(line, file=out, flush=True)

    def fits(c: Cell, left: float) -> bool:
        s = plan.seconds(c)
        if left <= 0:
            return False
        if s is None or s <= left:
            return True
        return s > hours * 3600.0 and c.checkpoint_every / plan.pace(c)[0] <= left

    def end(r: _Running) -> None:
        kind, line = _outcome(plan, r)
        counts[kind] += 1
        say(line)

    def stop_all(why: str) -> None:
        for r in running:
            r.interrupted = True
            _signal(r, signal.SIGINT)
        if running:
            say(f"[matrix] {why}: SIGINT to {len(running)} running cell(s) (run.py exits 130, resumable)")
        for sig, wait in ((None, INTERRUPT_GRACE_S), (signal.SIGTERM, 30.0), (signal.SIGKILL, 10.0)):
            late = [r for r in running if r.proc.poll() is None]
            for r in late:
                if sig is not None:
                    _signal(r, sig)
            t_end = time.time() + wait
            while any(r.proc.poll() is None for r in late) and time.time() < t_end:
                time.sleep(0.2)
        for r in running:
            r.proc.wait()
            end(r)
        running.clear()

    try:
        while True:
            while len(running) < jobs and queue:
                c = next((c for c in queue if fits(c, deadline - time.time())), None)
                if c is None:
                    break
                queue.remove(c)
                r = _start(plan, c, command)
                running.append(r)
                say(f"[matrix] started {c.name} ({c.state}{'' if c.resume else ', resume=false'}"
                    f"{', overwrite=true' if c.overwrite else ''}; {c.remaining:,} steps, {duration(plan.seconds(c))}; "
                    f"pid {r.proc.pid}, log {r.log})")
            if not running:
                break
            time.sleep(POLL_S)
            done = [r for r in running if r.proc.poll() is not None]
            for r in done:
                running.remove(r)
                end(r)
            if done:
                plan.paces = load_paces(plan.runs_dir)  # a finished run measured its kind: later estimates use it
            if running and time.time() >= deadline:
                stop_all(f"the {hours:g} h are up")
    except KeyboardInterrupt:
        stop_all("Ctrl-C")
        say("[matrix] stopped by Ctrl-C; the next make matrix resumes the interrupted cells from their checkpoints")
        return 130
    say(f"[matrix] sitting done: {counts['finished']} finished, {counts['failed']} failed, {counts['interrupted']} "
        f"stopped by the clock (they resume next time), {len(queue)} not started"
        + (" (their estimate does not fit in the time left)" if queue else ""))
    return 1 if counts["failed"] else 0
