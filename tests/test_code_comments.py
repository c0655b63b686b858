"""Comments and docstrings in adadex/ and conf/ say what the code is: no tracker issue numbers there.

The history behind the code (issues, commits, rejected experiments) lives in docs/history.md. This scans every
.py, .yaml and .md file under adadex/ and conf/ for "issue <number>" and lists each hit as file:line.
"""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SCANNED = ("adadex", "conf")
SUFFIXES = (".py", ".yaml", ".md", ".json")
ISSUE = re.compile(r"(?i)\bissues? #?[0-9]")

# paths not scanned (none)
PENDING: tuple[str, ...] = ()

# Hits inside string literals that are output (written into results files), not comments: changing them
# would change what the code records. Each entry is (file, the exact stripped line); an entry that no
# longer matches a hit fails the test, so the list cannot go stale.
OUTPUT_STRINGS: tuple[tuple[str, str], ...] = ()


def issue_hits(root: Path = ROOT) -> list[tuple[str, int, str]]:
    """(path relative to root, line number, stripped line) of every match outside PENDING."""
    hits = []
    for top in SCANNED:
        for path in sorted((root / top).rglob("*")):
            rel = path.relative_to(root).as_posix()
            if not path.is_file() or path.suffix not in SUFFIXES or rel.startswith(PENDING):
                continue
            for n, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
                if ISSUE.search(line):
                    hits.append((rel, n, line.strip()))
    return hits


def test_no_issue_numbers_in_code_comments():
    hits = issue_hits()
    allowed = set(OUTPUT_STRINGS)
    bad = [f"{rel}:{n}: {line}" for rel, n, line in hits if (rel, line) not in allowed]
    assert not bad, ("issue numbers in adadex/ or conf/ (say what the code is; history goes to docs/history.md):\n"
                     + "\n".join(bad))
    stale = sorted(allowed - {(rel, line) for rel, n, line in hits})
    assert not stale, f"OUTPUT_STRINGS entries that match no hit any more (remove them): {stale}"


def test_scan_sees_a_planted_hit(tmp_path):
    (tmp_path / "adadex" / "sub").mkdir(parents=True)
    (tmp_path / "conf").mkdir()
    (tmp_path / "adadex" / "sub" / "m.py").write_text("x = 1  # fixed in Issue #12\n")
    (tmp_path / "conf" / "c.yaml").write_text("# see issues 3 and 4\na: 1\n")
    (tmp_path / "adadex" / "analysis").mkdir()
    (tmp_path / "adadex" / "analysis" / "p.py").write_text("# issue 9\n")
    (tmp_path / "adadex" / "analysis" / "p.txt").write_text("issue 9: not a scanned suffix\n")
    (tmp_path / "adadex" / "sub" / "ok.md").write_text("no tissue 5 here; an issue without a number\n")
    assert [(rel, n) for rel, n, _ in issue_hits(tmp_path)] == [("adadex/analysis/p.py", 1), ("adadex/sub/m.py", 1),
                                                                 ("conf/c.yaml", 1)]
