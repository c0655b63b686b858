"""Figures a reviewer can read: the check every saved figure passes, and what `make tables` draws or skips."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from adadex.analysis import aggregate as agg
from adadex.analysis import figures, tables
from adadex.analysis.figures import plt

REPO = Path(__file__).resolve().parents[1]


def _fig(n_panels: int = 1, title: str | None = "a figure"):
    figures._style()
    fig, axes = plt.subplots(1, n_panels, figsize=(4 * n_panels, 3), squeeze=False, layout="constrained")
    if title:
        fig.suptitle(title)
    return fig, list(axes[0])


def _problems(fig) -> list[str]:
    try:
        return figures.figure_problems(fig)
    finally:
        plt.close(fig)


def test_a_readable_figure_passes():
    fig, (ax,) = _fig()
    ax.plot(np.arange(50), np.linspace(0, 1, 50), label="a run")
    ax.axhline(0.5, ls=":", label="the paper")
    figures._figure_legend(fig, [ax])
    assert _problems(fig) == []


@pytest.mark.parametrize("defect, expected", [
    ("no_title", "no title"),
    ("panel_titles_only", "no title"),
    ("empty_panel", "empty panel 'second'"),
    ("zero_bar_only", "empty panel"),
    ("repeated_legend", "legend repeats ['a run']"),
    ("legend_on_data", "legend covers"),
    ("offset_axis", "y axis in offset notation"),
])
def test_the_check_names_each_defect(defect, expected):
    fig, axes = _fig(2 if defect in ("empty_panel", "panel_titles_only") else 1,
                     title=None if defect in ("no_title", "panel_titles_only") else "a figure")
    ax = axes[0]
    x = np.linspace(0, 1, 200)
    if defect == "zero_bar_only":
        ax.bar([0, 1], [0.0, np.nan])
    elif defect == "offset_axis":
        ax.plot(x, 1000.0 + 1e-4 * x)
        ax.ticklabel_format(useOffset=True)
    else:
        ax.plot(x, x, label="a run")
    if defect == "repeated_legend":
        ax.plot(x, 1 - x, label="a run")
        ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1))
    if defect == "legend_on_data":
        ax.plot(x, np.full_like(x, 0.5), label="a level")
        ax.legend(loc="center")
    if len(axes) == 2:
        axes[0].set_title("first")
        axes[1].set_title("second")
        if defect == "panel_titles_only":
            axes[1].plot(x, x)
    problems = _problems(fig)
    assert any(expected in p for p in problems), problems


@pytest.mark.parametrize("defect", ["no title", "legend covers"])
def test_an_unreadable_figure_is_not_saved(tmp_path, defect):
    """save_checked checks the drawing it saves (one draw at the saved dpi): legend boxes and data in one layout."""
    fig, (ax,) = _fig(title=None if defect == "no title" else "a figure")
    x = np.linspace(0, 1, 200)
    ax.plot(x, np.full_like(x, 0.5), label="a level")
    if defect == "legend covers":
        ax.legend(loc="center")
    with pytest.raises(figures.FigureProblem, match=f"bad.png: {defect}"):
        figures.save_checked(fig, tmp_path / "bad.png")
    assert not (tmp_path / "bad.png").exists()
    fig, (ax,) = _fig()
    ax.plot(x, np.full_like(x, 0.5), label="a level")
    figures._figure_legend(fig, [ax])
    assert figures.save_checked(fig, tmp_path / "good.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def _record_saves(monkeypatch) -> dict[str, list[str]]:
    """From now on, every figure that goes through save_checked: file name -> [its suptitle, its panels' texts]."""
    seen: dict[str, list[str]] = {}
    real = figures.save_checked

    def recording(fig, path):
        seen[path.name] = [fig.get_suptitle()] + [t.get_text() for ax in fig.axes for t in ax.texts]
        return real(fig, path)

    monkeypatch.setattr(figures, "save_checked", recording)
    return seen


def _build_recording(monkeypatch, res: Path, out: Path, **kw) -> tuple[dict, dict[str, list[str]]]:
    """tables.build, recording the texts of every figure that went through save_checked (by file name)."""
    seen = _record_saves(monkeypatch)
    return tables.build(res, out, sweep_dirs=[], args_line="fixture", **kw), seen


def _check_index(r: dict, out: Path, seen: dict[str, list[str]]) -> list[str]:
    """Every PNG written went through the check and is in the index; returns the skip lines of the index."""
    pngs = sorted(p.name for p in (out / figures.FIG_DIR).glob("*.png"))
    assert pngs and pngs == sorted(seen)
    readme = (out / "README.md").read_text()
    for name in pngs:
        assert f"[{figures.FIG_DIR}/{name}]" in readme
        assert "steps" in seen[name][0], (name, seen[name][0])  # the budget in steps is in the title
    skipped = r["issues"][tables.SKIPPED_FIGURES_TITLE]
    assert f"## {tables.SKIPPED_FIGURES_TITLE} ({len(skipped)})" in readme
    assert not [s for s in skipped if "unreadable" in s]
    return skipped


def test_every_figure_of_the_fixture_tree_is_checked_and_indexed(tmp_path, monkeypatch, results_tree):
    res = results_tree.realistic_tree(tmp_path / "results", small=True)
    r, seen = _build_recording(monkeypatch, res, tmp_path / "out")
    skipped = _check_index(r, tmp_path / "out", seen)
    assert {"following_vs_mapping_sugar_pose2.png", "bars_ours_vs_paper_table1_main_cpu.png",
            "curriculum_curriculum_figure_cpu.png"} <= set(seen)
    assert not [s for s in skipped if "following_vs_mapping" in s]


@pytest.mark.slow
def test_committed_results_draw_only_readable_figures(tmp_path, monkeypatch):
    """`make tables` on the repository's own results: every figure passes the check, every skip has its reason."""
    r, seen = _build_recording(monkeypatch, REPO / "results", tmp_path / "out")
    skipped = _check_index(r, tmp_path / "out", seen)
    assert all("not drawn" in s or "skipped" in s for s in skipped), skipped


def test_following_vs_mapping_compares_like_with_like(tmp_path, results_tree):
    res = tmp_path / "results"
    for exp in ("ours", "vividex"):
        results_tree.write_run(res, "main_table", exp, "sugar_pose2", 0, 0.5, trace=True)
    results_tree.write_run(res, "main_table", "ours", "sugar_pose2", 1, 0.5, budget="cpu_1m", trace=True)
    results_tree.write_run(res, "main_table", "ours", "mustard_pose1", 0, 0.5, trace=True)
    notes: list[str] = []
    produced = figures.following_vs_mapping(agg.load_results(res), tmp_path / "figs", notes)
    assert [(p, n) for p, _, n in produced] == [("figures/following_vs_mapping_sugar_pose2.png", 2)]
    assert len(notes) == 1 and "not drawn for mustard_pose1" in notes[0]


def test_a_zero_bar_is_labelled_not_left_invisible(tmp_path, monkeypatch, results_tree):
    res = tmp_path / "results"
    for seed in range(2):
        results_tree.write_run(res, "main_table", "ours", "sugar_pose2", seed, 0.0)
    results = agg.load_results(res, sources=agg.TABLE_SOURCES)
    seen = _record_saves(monkeypatch)
    figures.bars_ours_vs_paper(agg.aggregate(results), tmp_path, [], res)
    labels = seen["bars_ours_vs_paper_table1_main_cpu.png"][1:]  # the one panel's texts
    assert "0 %\nn=2" in labels and labels.count("no runs") == 7
