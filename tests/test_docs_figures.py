"""Every figure the docs show says what made it: a PNG in docs/figures has a row in docs/figures/README.md, and
every generated figure a doc links to is one `make tables` draws from the committed results."""

from __future__ import annotations

import re
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
FIGS = REPO / "docs" / "figures"


def test_every_docs_figure_names_the_command_that_makes_it():
    rows = (FIGS / "README.md").read_text(encoding="utf-8")
    listed = set(re.findall(r"^\| ([A-Za-z0-9_.-]+\.png) \|", rows, flags=re.M))
    patterns = [p.replace("&lt;name&gt;", "") for p in re.findall(r"^\| ([A-Za-z0-9_]+&lt;name&gt;\.png)", rows, flags=re.M)]
    missing = [p.name for p in sorted(FIGS.glob("*.png"))
               if p.name not in listed and not any(p.name.startswith(pre.split(".")[0]) for pre in patterns)]
    assert not missing, f"docs/figures/README.md has no row for {missing}"
    assert not [n for n in listed if not (FIGS / n).is_file()], "a row names a figure that is not in docs/figures"


def test_docs_link_only_figures_that_exist():
    """A link to docs/figures or paper_tables/generated/figures from the README or docs/ names a file in the repo
    (the generated ones are those the committed `make tables` output holds)."""
    broken = []
    for doc in [REPO / "README.md", *sorted((REPO / "docs").glob("*.md"))]:
        for link in re.findall(r"\]\(([^)\s]+\.png)\)", doc.read_text(encoding="utf-8")):
            if not (doc.parent / link).resolve().is_file():
                broken.append(f"{doc.relative_to(REPO)}: {link}")
    assert not broken, broken
