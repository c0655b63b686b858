"""The paper's reported numbers (paper_tables/paper/*.csv) and the table layouts they define.

The CSVs are the single source of the paper's numbers; this module only reads them and knows the
row/column order of each table. Values are percent, as printed in the paper.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import pandas as pd

REPO_ROOT = Path(__file__).resolve().parents[2]
PAPER_DIR = REPO_ROOT / "paper_tables" / "paper"

OBJECTS = ("mustard", "bleach", "cracker", "sugar")
ENVS = tuple(f"{o}_pose{p}" for o in OBJECTS for p in (1, 2))
OBJECT_LABELS = {"mustard": "Mustard bottle", "bleach": "Bleach cleanser", "cracker": "Cracker box", "sugar": "Sugar box"}
TASKS = ("T1", "T2", "T3", "T4", "T5")
SKILLS = ("bleach_bottom", "bleach_upper_middle", "bleach_lying")
SKILL_LABELS = {"bleach_bottom": "Skill 1 (bottom)", "bleach_upper_middle": "Skill 2 (upper middle)", "bleach_lying": "Skill 3 (lying)"}


@dataclass(frozen=True)
class TableSpec:
    """One of the paper's env tables (I or II): which sweep feeds it and which rows it has."""

    key: str  # file stem, e.g. "table1_main"
    title: str  # e.g. "Table I"
    label: str  # the paper's LaTeX label
    sweep: str  # sweep whose runs fill the suite rows
    rows: tuple[tuple[str, str], ...]  # (exp, display label) in the paper's order
    ours_exp: str = "ours"  # the exp that is the paper's "Ours" row (bar chart)
    paper_note: str = ""  # the paper's protocol for its rows, as far as it states one


TABLE1 = TableSpec(
    key="table1_main",
    title="Table I",
    label="tab:main_result",
    sweep="main_table",
    rows=(("vividex", "ViViDex"), ("vividex_curriculum", "ViViDex (w/ curriculum)"), ("ours", "Ours")),
    paper_note="200M env steps, tested with randomised initial poses, 5 independent trials",
)
TABLE2 = TableSpec(
    key="table2_ablation",
    title="Table II",
    label="tab:ablation",
    sweep="ablation_table",
    rows=(
        ("ablation_no_traj", "w/o trajectory following"),
        ("ablation_no_contact", "w/o contact reward"),
        ("ablation_no_height", "w/o height reward"),
        ("ablation_full", "Ours (full reward, fixed pose)"),
    ),
    ours_exp="ablation_full",
    paper_note="fixed initial object pose; the paper gives no separate step budget for the ablations",
)
ENV_TABLES = (TABLE1, TABLE2)
# The curriculum figure: sweep, objects, and which exps belong to it (zeta_<v> and direct).
CURRICULUM_SWEEP = "curriculum_figure"
CURRICULUM_ENVS = ("sugar_pose1", "sugar_pose2")


def _read(name: str, paper_dir: Path | None) -> pd.DataFrame:
    path = Path(paper_dir or PAPER_DIR) / f"{name}.csv"
    if not path.is_file():
        raise FileNotFoundError(f"paper numbers missing: {path}")
    return pd.read_csv(path, dtype={"value_pct": float})


def env_table(spec: TableSpec, paper_dir: Path | None = None) -> dict[tuple[str, str], float]:
    """{(exp, env or 'avg'): percent} for Table I or II."""
    df = _read(spec.key, paper_dir)
    return {(str(r.exp), str(r.env)): float(r.value_pct) for r in df.itertuples()}


def skill_selection(paper_dir: Path | None = None) -> dict[tuple[str, str], float]:
    """Table III: {(skill, task): P(skill | task) in percent} for the paper's VLM."""
    df = _read("table3_skill_selection", paper_dir)
    return {(str(r.skill), str(r.task)): float(r.value_pct) for r in df.itertuples()}


def selection_success(paper_dir: Path | None = None) -> dict[tuple[str, str], float]:
    """Table IV: {(backend 'random'|'vlm', task): success percent}."""
    df = _read("table4_selection_success", paper_dir)
    return {(str(r.backend), str(r.task)): float(r.value_pct) for r in df.itertuples()}


def real_robot(paper_dir: Path | None = None) -> pd.DataFrame:
    """Table V rows (exp, object, value_pct, note); hardware results, not reproducible in simulation."""
    return _read("table5_real_robot", paper_dir)


def paper_value_for(sweep: str, exp: str, env: str, paper_dir: Path | None = None) -> float | None:
    """The paper's number for a (sweep, exp, env) cell: Table II for the ablation sweep, else Table I, else II."""
    t1, t2 = env_table(TABLE1, paper_dir), env_table(TABLE2, paper_dir)
    order = (t2, t1) if sweep == TABLE2.sweep else (t1, t2)
    for table in order:
        if (exp, env) in table:
            return table[(exp, env)]
    return None
