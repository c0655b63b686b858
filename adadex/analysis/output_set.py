"""The generated tables' folder, replaced as one set: built in a temporary sibling folder and swapped in by renames,
so a failure or a kill mid-run leaves the previous set whole (recover() tidies a killed run's leftovers); only a
folder the tool made (MARKER, or the index's own header) is replaced (check_out refuses anything else)."""

from __future__ import annotations

import os
import re
import secrets
import shutil
from pathlib import Path

# The output folder is the tool's own: MARKER says so, and every run replaces the folder's whole content.
MARKER = ".adadex-tables"
MARKER_TEXT = ("This folder is written by `python -m adadex.analysis.tables` (`make tables`): each run replaces its whole\n"
               "content as one set. This file marks it as the tool's own; any other non-empty folder is refused.\n")
README_HEAD = "# Generated tables and figures"
README_TAIL = "do not edit by hand (rerun instead)."



class OutputRefused(ValueError):
    """--out names a folder that `tables` must not write into (nothing is written or deleted)."""


def _made_by_tables(out: Path) -> bool:
    """`out` carries MARKER, or is an index written before the marker existed (its README.md's own header)."""
    if (out / MARKER).is_file():
        return True
    try:
        head = (out / "README.md").read_text(encoding="utf-8").splitlines()[:3]
    except (OSError, UnicodeDecodeError):
        return False
    return len(head) == 3 and head[0] == README_HEAD and head[2].startswith("Made by `") and head[2].endswith(README_TAIL)


def check_out(out: Path) -> None:
    """Refuse (OutputRefused, one line) an --out whose content is not the tool's to replace: a file or link, the
    current folder or one holding it, or an existing non-empty folder without MARKER (a copy of docs/, `.`)."""
    if out.is_symlink() or (out.exists() and not out.is_dir()):
        raise OutputRefused(f"--out {out}: not a folder (a file or a link); nothing written")
    if not out.exists():
        return
    here = Path.cwd().resolve()
    if out.resolve() == here or out.resolve() in here.parents:
        raise OutputRefused(f"--out {out}: is the current folder or holds it; nothing written or deleted")
    if any(out.iterdir()) and not _made_by_tables(out):
        raise OutputRefused(f"--out {out}: an existing non-empty folder that `tables` did not make (no {MARKER} file); "
                            "refusing to replace its content, nothing written or deleted (name a new or empty folder)")


_SIBLING = re.compile(r"\.(?P<name>.+)\.tables-(?P<kind>new|old|del)\.(?P<pid>\d+)\.[0-9a-f]+")


def _sibling(out: Path, kind: str, token: str) -> Path:
    """Temporary sibling of `out`: `new` (the set being built), `old` (the previous set, renamed aside), `del`."""
    return out.parent / f".{out.name}.tables-{kind}.{token}"


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def recover(out: Path) -> None:
    """Clean the temporary siblings of `out` that a killed run left (its pid is gone): a run killed between its
    two renames left the previous set renamed aside, which is put back; unfinished or half-deleted sets go."""
    if not out.parent.is_dir():
        return
    left = []
    for p in out.parent.iterdir():
        m = _SIBLING.fullmatch(p.name)
        if m and m["name"] == out.name and p.is_dir() and not _alive(int(m["pid"])):
            left.append((p.stat().st_mtime, m["kind"], p))
    for _, kind, p in sorted(left, reverse=True):
        if kind == "old" and not out.exists():
            os.rename(p, out)  # the newest whole previous set
    for _, _, p in left:
        if p.exists():
            shutil.rmtree(p)


def replace_set(out: Path, files: dict[str, str], draw) -> None:
    """Write `files` (+ MARKER, + what `draw(folder)` saves) into a new sibling folder, then swap it in by renames:
    an exception or a kill mid-run leaves the previous set whole (and recover() tidies up at the next start)."""
    out.parent.mkdir(parents=True, exist_ok=True)
    token = f"{os.getpid()}.{secrets.token_hex(4)}"
    new, old = _sibling(out, "new", token), _sibling(out, "old", token)
    new.mkdir()
    try:
        draw(new)
        for rel, text in sorted({**files, MARKER: MARKER_TEXT}.items()):  # plain writes: the folder is the unit
            (new / rel).parent.mkdir(parents=True, exist_ok=True)
            (new / rel).write_text(text, encoding="utf-8")
        if out.exists():
            os.rename(out, old)
            try:
                os.rename(new, out)
            except OSError:
                os.rename(old, out)
                raise
            trash = _sibling(out, "del", token)  # renamed first, so a half-deleted set is never put back
            os.rename(old, trash)
            shutil.rmtree(trash)
        else:
            os.rename(new, out)
    finally:
        if new.exists():
            shutil.rmtree(new, ignore_errors=True)
