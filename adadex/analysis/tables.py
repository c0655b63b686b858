"""`make tables`: results/ -> paper_tables/generated/ (Markdown + LaTeX tables I-V, PNG figures, README index).

    python -m adadex.analysis.tables --results results --out paper_tables/generated
    python -m adadex.analysis.tables --results outputs/make_run/results --out outputs/make_run/tables --quick

Cells are `mean ± std (n)` in percent over seeds (std: sample std, ddof=1), beside the paper's value.
Runs of different budgets or reference versions never share a cell: a sweep with several gets one table
per (budget, reference) (`--strict-budget` refuses a mixed-budget cell instead). A cell's provenance tags
in brackets ([d,h,f,s], aggregate.TAG_LEGEND) are explained in its caption, which names the full commits
(with -dirty). `--quick` prints the per-cell summary and writes Markdown only (no LaTeX, no figures).

Only what the tables and figures declare is read: aggregate.TABLE_SOURCES (the one mapping: each table or
figure, its sweep folders under --results and the budgets it shows). Every other sub-folder (diagnosis/,
bench/, an undeclared probe) and every run at a budget its table does not declare is one line on the console
and in the index's "Skipped" section, with its reason. `--all-runs` reads every run instead (a trial's own
results folder: `make run`).

The output folder is the tool's own and is replaced as one set: built in a temporary sibling folder, then
swapped in by renames, so a failure or kill mid-run leaves the previous set whole (a killed run's leftovers
are tidied at the next start; adadex.analysis.output_set). It must be new, empty, or carry the MARKER file (`.adadex-tables`, written in
every set; an index written before the marker existed, README.md's own header, counts too): anything else
(a copy of docs/, `.`) is refused in one line with exit 2, nothing written or deleted.

A broken result file (aggregate.Results.broken: an unreadable metrics.json, a rate that is a string, NaN or
outside 0..1, a truncated curve.csv) is never data: its run counts as `k broken` in its cell (missing), its
curve is not drawn, the tables are written without it, each broken file is one `broken: <path>: <problem>`
line on stderr, and the exit code is 3, so `make tables` still writes everything but does not pass silently.
Exit codes: 0 written; 1 writing failed (previous set kept); 2 refused (a missing --results, an --out that
is not the tool's, a mixed-budget cell with --strict-budget), nothing written; 3 written, broken files listed.
"""

from __future__ import annotations

import argparse
import math
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from adadex.analysis import aggregate as agg
from adadex.analysis import grid, paper
from adadex.analysis.output_set import README_HEAD, README_TAIL, OutputRefused, check_out, recover, replace_set

DASH_MD, DASH_TEX = "—", "--"
STD_NOTE = "std = sample std over seeds (ddof=1); a single seed has no std (shown as –)"
EXIT_REFUSED, EXIT_BROKEN = 2, 3
BROKEN_TITLE = "Broken files (not used as data)"
SKIPPED_TITLE = "Skipped (read by no table or figure)"
SKIPPED_FIGURES_TITLE = "Figures not drawn (each with its reason)"


@dataclass
class Output:
    """Files rendered in memory: {relative path: text}, plus the index entries."""

    files: dict[str, str] = field(default_factory=dict)
    index: list[tuple[str, str, int]] = field(default_factory=list)  # (path, description, runs used)

    def add(self, path: str, text: str, desc: str, runs: int) -> None:
        self.files[path] = text
        self.index.append((path, desc, runs))


# ------------------------------------------------------------------------------------------ formatting


def tex_escape(s: str) -> str:
    rep = {"\\": r"\textbackslash{}", "&": r"\&", "%": r"\%", "$": r"\$", "#": r"\#", "_": r"\_", "{": r"\{",
           "}": r"\}", "~": r"\textasciitilde{}", "^": r"\textasciicircum{}", "±": r"$\pm$", "—": "--", "–": "--"}
    return "".join(rep.get(c, c) for c in str(s))


def _num(x: float, nd: int = 1) -> str:
    return f"{x:.{nd}f}"


def cell_text(mean: float, std: float, n: int, n_failed: int = 0, tex: bool = False, tags: str = "",
              n_broken: int = 0) -> str:
    """`mean ± std (n)`; `—` when no successful run; failed runs and runs with a broken file noted (they are
    missing, never a value); provenance tags as ` [d,h]`."""
    fail = (f"; {n_failed} failed" if n_failed else "") + (f"; {n_broken} broken" if n_broken else "")
    tag = f" [{tags}]" if isinstance(tags, str) and tags else ""
    if n == 0 or not np.isfinite(mean):
        base = DASH_TEX if tex else DASH_MD
        return f"{base} (0{fail})" if fail else base
    sd = _num(std) if np.isfinite(std) else ("--" if tex else "–")
    if tex:
        return (f"${_num(mean)} \\pm {sd}$ ({n}{fail}){tag}" if np.isfinite(std)
                else f"${_num(mean)} \\pm$ -- ({n}{fail}){tag}")
    return f"{_num(mean)} ± {sd} ({n}{fail}){tag}"


def paper_text(v: float | None, tex: bool = False) -> str:
    if v is None or not np.isfinite(v):
        return DASH_TEX if tex else DASH_MD
    return f"{v:.2f}"


def _commits_of(cells: pd.DataFrame) -> str:
    cs = sorted({c for v in cells["git_commit"] for c in str(v).split(",") if c and c != "unknown"})
    return ", ".join(cs) if cs else "unknown"


def _steps_of(cells: pd.DataFrame) -> str:
    ss = sorted({int(s) for v in cells["total_steps"] for s in str(v).split(",") if s})
    return ", ".join(f"{s:,}" for s in ss) if ss else "unknown"


def md_table(header: list[str], rows: list[list[str]], align: str = "l") -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join([":---"] + [":---:"] * (len(header) - 1)) + "|"]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines) + "\n"


def _tex_tabular(colspec: str, head: list[str], rows: list[list[str]], rule_after: set[int] | None = None) -> str:
    out = [f"\\begin{{tabular}}{{{colspec}}}", "\\hline"]
    out += head
    out.append("\\hline")
    for i, r in enumerate(rows):
        out.append(" & ".join(r) + " \\\\")
        if rule_after and i in rule_after:
            out.append("\\hline")
    out += ["\\hline", "\\end{tabular}"]
    return "\n".join(out)


def _tex_float(env: str, tabular: str, caption: str, label: str) -> str:
    return "\n".join(
        [f"\\begin{{{env}}}[t]", "\\centering", "\\small", tabular, f"\\caption{{{caption}}}", f"\\label{{{label}}}",
         f"\\end{{{env}}}", ""]
    )


# -------------------------------------------------------------------------------------- tables I and II


def _env_header_md() -> list[str]:
    return ["SR (%)"] + [e.replace("_pose", " pose-") for e in paper.ENVS] + ["Avg"]


def _env_header_tex() -> list[str]:
    objs = " & ".join(
        f"\\multicolumn{{2}}{{c|}}{{{tex_escape(paper.OBJECT_LABELS[o])}}}" for o in paper.OBJECTS
    )
    poses = " & ".join(["pose-1 & pose-2"] * len(paper.OBJECTS))
    return [f"SR (\\%) & {objs} & Avg \\\\", f" & {poses} & \\\\"]


def _avg_cell(means: list[float], tex: bool) -> str:
    present = [m for m in means if np.isfinite(m)]
    if not present:
        return DASH_TEX if tex else DASH_MD
    tail = "" if len(present) == len(means) else f" [{len(present)}/{len(means)} envs]"
    return f"{np.mean(present):.1f}{tail}"


def env_table(spec: paper.TableSpec, cells: pd.DataFrame, paper_dir: Path | None = None) -> tuple[str, str, int]:
    """Markdown and LaTeX for Table I or II, one block per budget found in the sweep; runs used."""
    ref = paper.env_table(spec, paper_dir)
    sel = cells[cells["sweep"] == spec.sweep]
    blocks = sorted(set(zip(sel["budget"], sel["reference"]))) or [(None, None)]
    md_parts, tex_parts = [f"# {spec.title} (paper label `{spec.label}`)\n"], []
    runs_used = int(sel["n"].sum() + sel["n_failed"].sum() + sel["n_broken"].sum()) if not sel.empty else 0
    for budget, reference in blocks:
        g = sel[(sel["budget"] == budget) & (sel["reference"] == reference)] if budget is not None else sel.iloc[0:0]
        by = {(r.exp, r.env): r for r in g.itertuples()}
        exps = [(e, lab) for e, lab in spec.rows] + [(e, e) for e in sorted(set(g["exp"]) - {e for e, _ in spec.rows})]
        md_rows, tex_rows, rules = [], [], set()
        for exp, lab in exps:
            if budget is not None:
                cs = [by.get((exp, env)) for env in paper.ENVS]
                md = [cell_text(c.mean_pct, c.std_pct, c.n, c.n_failed, tags=c.tags, n_broken=c.n_broken) if c else DASH_MD
                      for c in cs]
                tx = [cell_text(c.mean_pct, c.std_pct, c.n, c.n_failed, tex=True, tags=c.tags, n_broken=c.n_broken)
                      if c else DASH_TEX for c in cs]
                means = [c.mean_pct if c else math.nan for c in cs]
                md_rows.append([f"{lab} (this suite)"] + md + [_avg_cell(means, False)])
                tex_rows.append([tex_escape(f"{lab} (this suite)")] + tx + [tex_escape(_avg_cell(means, True))])
            if any((exp, env) in ref for env in paper.ENVS):
                pv = [ref.get((exp, env)) for env in list(paper.ENVS) + ["avg"]]
                md_rows.append([f"{lab} (paper)"] + [paper_text(v) for v in pv])
                tex_rows.append([tex_escape(f"{lab} (paper)")] + [paper_text(v, tex=True) for v in pv])
            rules.add(len(tex_rows) - 1)
        rules.discard(len(tex_rows) - 1)
        if budget is None:
            suite = f"no runs in sweep `{spec.sweep}` yet: paper rows only"
            suite_tex = f"no runs in sweep {tex_escape(spec.sweep)} yet: paper rows only"
        else:
            legend = agg.tags_legend(g["tags"])
            suite = (f"suite rows: sweep `{spec.sweep}`, budget `{budget}` (total_steps {_steps_of(g)}), "
                     f"robot reference {reference}, git commit {_commits_of(g)}; cell = mean ± std (n seeds), {STD_NOTE}; "
                     f"{DASH_MD} = no successful run; Avg = mean of the env means" + (f"; {legend}" if legend else "")
                     + ("; k broken = runs with a broken file (listed in README.md), counted as missing"
                        if g["n_broken"].sum() else ""))
            suite_tex = tex_escape(suite.replace("`", ""))
        paper_note = f"paper rows: the paper's reported numbers ({spec.paper_note})"
        title = f"{spec.title}: test success rate (%) in simulation"
        md_parts.append(f"**{title}.** {suite}; {paper_note}.\n\n" + md_table(_env_header_md(), md_rows))
        tab = _tex_tabular("l|cc|cc|cc|cc|c", _env_header_tex(), tex_rows, rules)
        lab = f"{spec.label}_generated" + (f"_{budget}" if budget else "") + \
            (f"_{str(reference).replace(' ', '_')}" if budget and len(blocks) > 1 else "")
        tex_parts.append(_tex_float("table*", tab, f"{tex_escape(title)}. {suite_tex}; {tex_escape(paper_note)}.",
                                    tex_escape(lab).replace("\\_", "_")))
    return "\n".join(md_parts), "\n".join(tex_parts), runs_used


# ------------------------------------------------------------------------------------ tables III and IV


def _backend_order(backends: list[str]) -> list[str]:
    rank = {"vlm": 0, "offline": 1, "random": 9}
    return sorted(backends, key=lambda b: (rank.get(b, 5), b))


def _sel_caption(sel: dict[str, dict]) -> str:
    if not sel:
        return "no selection results yet (results/selection/<backend>/selection.json): paper rows only"
    parts = []
    for b in _backend_order(list(sel)):
        d = sel[b]
        pol = f", policies `{d['policies']}`" if d.get("policies") else ""
        parts.append(f"backend `{b}`: budget `{d.get('budget', 'unknown')}`{pol}, git commit {d.get('git_commit', 'unknown')}")
    return "suite rows: " + "; ".join(parts) + "; cell = percent (trials)"


def skill_table(sel: dict[str, dict], paper_dir: Path | None = None) -> tuple[str, str]:
    ref = paper.skill_selection(paper_dir)
    mats = {b: agg.selection_matrix(sel[b]) for b in sel}
    backends = _backend_order([b for b in sel if b != "random"]) + (["random"] if "random" in sel else [])
    md_rows, tex_rows, rules = [], [], set()
    for skill in paper.SKILLS:
        lab = paper.SKILL_LABELS[skill]
        for b in backends:
            m = mats[b]
            row = []
            for t in paper.TASKS:
                r = m[(m["task"] == t) & (m["skill"] == skill)]
                row.append(f"{r['p_pct'].iloc[0]:.0f} ({int(r['trials'].iloc[0])})" if len(r) and np.isfinite(r["p_pct"].iloc[0]) else DASH_MD)
            md_rows.append([f"{lab}, {b} (this suite)"] + row)
            tex_rows.append([tex_escape(f"{lab}, {b} (this suite)")] + [tex_escape(c) for c in row])
        pv = [ref.get((skill, t)) for t in paper.TASKS]
        md_rows.append([f"{lab}, VLM (paper)"] + [f"{v:.0f}" if v is not None else DASH_MD for v in pv])
        tex_rows.append([tex_escape(f"{lab}, VLM (paper)")] + [f"{v:.0f}" if v is not None else DASH_TEX for v in pv])
        rules.add(len(tex_rows) - 1)
    rules.discard(len(tex_rows) - 1)
    cap = f"Table III: P(skill | task) (%). {_sel_caption(sel)}; paper rows: GPT-4 selection, 25 trials per task"
    md = "# Table III (paper label `tab:vlm1`)\n\n" + f"**{cap}.**\n\n" + md_table(["P(skill \\| task) (%)", *paper.TASKS], md_rows)
    tab = _tex_tabular("l|ccc|cc", [f"P(skill $|$ task) (\\%) & {' & '.join(paper.TASKS)} \\\\"], tex_rows, rules)
    tex = _tex_float("table", tab, tex_escape(cap.replace("`", "")), "tab:vlm1_generated")
    return md, tex


# Suite rows say which selector made them: the offline selector stands in the VLM group but is no VLM.
_SUITE_SELECTOR_LABELS = {"random": "Random selection", "vlm": "VLM-based selection",
                          "offline": "Offline selector (rule-based, no VLM)"}


def selection_table(sel: dict[str, dict], paper_dir: Path | None = None) -> tuple[str, str]:
    ref = paper.selection_success(paper_dir)
    md_rows, tex_rows = [], []
    groups = [("random", "Random selection", ["random"]), ("vlm", "VLM-based selection", _backend_order([b for b in sel if b != "random"]))]
    for pkey, plab, backends in groups:
        for b in backends:
            if b not in sel:
                continue
            m = agg.selection_matrix(sel[b]).drop_duplicates("task")
            row = []
            for t in paper.TASKS:
                r = m[m["task"] == t]
                row.append(f"{r['success_pct'].iloc[0]:.0f} ({int(r['trials'].iloc[0])})" if len(r) and np.isfinite(r["success_pct"].iloc[0]) else DASH_MD)
            lab = _SUITE_SELECTOR_LABELS.get(b, f"{plab}, backend {b}")
            md_rows.append([f"{lab} (this suite)"] + row)
            tex_rows.append([tex_escape(f"{lab} (this suite)")] + [tex_escape(c) for c in row])
        pv = [ref.get((pkey, t)) for t in paper.TASKS]
        md_rows.append([f"{plab} (paper)"] + [f"{v:.0f}" if v is not None else DASH_MD for v in pv])
        tex_rows.append([tex_escape(f"{plab} (paper)")] + [f"{v:.0f}" if v is not None else DASH_TEX for v in pv])
    cap = f"Table IV: success rate (%) of skill selection and execution. {_sel_caption(sel)}; paper rows: 25 trials per task"
    md = "# Table IV (paper label `tab:vlm2`)\n\n" + f"**{cap}.**\n\n" + md_table(["SR (%)", *paper.TASKS], md_rows)
    tab = _tex_tabular("l|ccc|cc", [f"SR (\\%) & {' & '.join(paper.TASKS)} \\\\"], tex_rows)
    tex = _tex_float("table", tab, tex_escape(cap.replace("`", "")), "tab:vlm2_generated")
    return md, tex


# -------------------------------------------------------------------------------------------- table V


def real_robot_table(results: agg.Results, paper_dir: Path | None = None) -> tuple[str, str]:
    df = paper.real_robot(paper_dir)
    objs = ["mustard", "bleach", "cracker"]
    md_rows, tex_rows = [], []
    for exp, lab in (("vividex", "ViViDex"), ("ours", "Ours")):
        vals = [df[(df["exp"] == exp) & (df["object"] == o)]["value_pct"] for o in objs]
        row = [f"{v.iloc[0]:.0f}" if len(v) else DASH_MD for v in vals]
        md_rows.append([f"{lab} (paper, real robot)"] + row)
        tex_rows.append([tex_escape(f"{lab} (paper, real robot)")] + row)
    na = "hardware: not reproducible in simulation"
    md_rows.append(["this suite"] + [na] * 3)
    tex_rows.append(["this suite"] + [tex_escape(na)] * 3)
    exported = []
    if results.root.is_dir():
        exported = sorted({p.parent.relative_to(results.root).as_posix() for p in results.root.rglob("export.json")
                           if (p.parent / "trajectory.csv").is_file() or (p.parent / "trajectory.npz").is_file()})
    provides = ("The suite provides what a real-robot run starts from: the joint trajectory exported by "
                "`python -m adadex.deploy export --skill NAME --object-pose POSE.txt --out DIR` (a sim rollout of the "
                "skill from an estimated object pose; writes trajectory.csv, trajectory.npz and export.json for a "
                "joint tracking controller on the xArm7 + Ability Hand).")
    found = ("Exported trajectories found under the results root: " + ", ".join(f"`{p}/`" for p in exported)) if exported \
        else "No exported joint trajectory found under the results root yet."
    cap = "Table V: real-robot success rate (%) from the paper; hardware results, not reproducible in simulation"
    md = ("# Table V (paper label `tab:real`)\n\n" + f"**{cap}.**\n\n"
          + md_table(["SR (%)", "mustard", "bleach", "cracker"], md_rows) + f"\n{provides}\n\n{found}\n")
    tab = _tex_tabular("l|ccc", ["SR (\\%) & Mustard bottle & Bleach cleanser & Cracker box \\\\"], tex_rows, {1})
    tex = _tex_float("table", tab, tex_escape(cap + ". " + provides.replace("`", "")), "tab:real_generated")
    return md, tex


# ----------------------------------------------------------------------------------------------- summary


def summary_frame(cells: pd.DataFrame, paper_dir: Path | None = None) -> pd.DataFrame:
    rows = []
    for r in cells.itertuples():
        pv = paper.paper_value_for(r.sweep, r.exp, r.env, paper_dir)
        rows.append(dict(sweep=r.sweep, exp=r.exp, env=r.env, budget=r.budget, reference=r.reference,
                         suite=cell_text(r.mean_pct, r.std_pct, r.n, r.n_failed, tags=r.tags, n_broken=r.n_broken),
                         paper=paper_text(pv), mean_pct=r.mean_pct, std_pct=r.std_pct, n=r.n, n_failed=r.n_failed,
                         seeds=r.seeds, total_steps=r.total_steps, git_commit=r.git_commit, tags=r.tags,
                         n_broken=r.n_broken))
    return pd.DataFrame(rows, columns=["sweep", "exp", "env", "budget", "reference", "suite", "paper", "mean_pct", "std_pct", "n",
                                       "n_failed", "seeds", "total_steps", "git_commit", "tags", "n_broken"])


def summary_md(summ: pd.DataFrame) -> str:
    legend = agg.tags_legend(summ["tags"]) if not summ.empty else ""
    head = ("# All cells\n\n**Test success rate (%) per cell (sweep, exp, env, budget, robot reference).** cell = mean ± std "
            f"(n seeds), {STD_NOTE}; paper = the paper's number for that exp/env (Table II for the ablation sweep, else "
            "Table I); reference = version of the robot reference the runs used (v1: before References v2, 7b6ed61); "
            f"git commit = full commit of every run in the cell{'; ' + legend if legend else ''}.\n\n")
    if summ.empty:
        return head + "No runs found.\n"
    rows = [[r.sweep, r.exp, r.env, r.budget, r.reference, r.suite, r.paper, r.total_steps or "unknown", r.git_commit]
            for r in summ.itertuples()]
    return head + md_table(["sweep", "exp", "env", "budget", "reference", "this suite", "paper", "total_steps", "git commit"], rows)


# ----------------------------------------------------------------------------------------------- driver


def _run_counts(results: agg.Results) -> str:
    """`(a ok, b failed[, c broken])` of the runs read."""
    n_broken = int((results.runs["status"] == agg.BROKEN).sum())
    return f"({len(results.ok)} ok, {len(results.failed) - n_broken} failed" + (f", {n_broken} broken" if n_broken else "") + ")"


def _readme(args_line: str, results: agg.Results, out: Output, figs: list[tuple[str, str, int]], issues: dict[str, list[str]],
            sources: bool = True) -> str:
    runs = results.runs
    lines = [README_HEAD, "", f"Made by `{args_line}`; {README_TAIL}", ""]
    if sources:
        lines += ["Built from (aggregate.TABLE_SOURCES: each table or figure, the results sub-folders and budgets it "
                  "reads; nothing else is read):"]
        lines += [f"- {x}" for x in agg.source_lines()] + [""]
    else:
        lines += ["Built from every run under the results folder (--all-runs).", ""]
    if runs.empty:
        lines.append("Runs read: none.")
    else:
        lines.append(f"Runs read: {len(runs)} {_run_counts(results)}.")
        for (sweep, budget), g in runs.groupby(["sweep", "budget"], sort=True):
            lines.append(f"- sweep `{sweep}`, budget `{budget}`: {len(g)} runs ({int((g['status'] == 'ok').sum())} ok), "
                         f"exps {', '.join(sorted(set(g['exp'])))}")
    if results.selection:
        for b in _backend_order(list(results.selection)):
            lines.append(f"- selection backend `{b}`: `{results.selection_paths[b]}`")
    lines += ["", "| file | content | runs used |", "|:---|:---|---:|"]
    for path, desc, n in sorted(out.index + figs):
        lines.append(f"| [{path}]({path}) | {desc} | {n} |")
    for title, items in issues.items():
        lines += ["", f"## {title} ({len(items)})", ""]
        lines += [f"- {x}" for x in items] if items else ["none"]
    return "\n".join(lines) + "\n"


def build(results_dir: str | Path, out_dir: str | Path, quick: bool = False, strict_budget: bool = False,
          paper_dir: Path | None = None, sweep_dirs: list[Path] | None = None, args_line: str | None = None,
          all_runs: bool = False) -> dict:
    """Read results, replace the output set of `out_dir` as a whole (OutputRefused for a folder that is not the
    tool's); returns a dict (files, summary frame, issues, broken files) for callers and tests.

    Only what the tables and figures declare is read (aggregate.TABLE_SOURCES: sweep folders and budgets);
    every folder and run left out is listed (issues[SKIPPED_TITLE]). all_runs: every run under `results_dir`
    (a trial's own results folder, `make run`), as before the sources existed."""
    out_dir = Path(out_dir)
    recover(out_dir)
    check_out(out_dir)
    results = agg.load_results(results_dir, sources=None if all_runs else agg.TABLE_SOURCES)
    cells = agg.aggregate(results, strict_budget=strict_budget)
    issues = {
        SKIPPED_TITLE: list(results.skipped),
        "Failed runs": grid.failed_report(results),
        BROKEN_TITLE: list(results.broken),
        "Missing cells and seeds": grid.missing_report(results, sweep_dirs),
        "Notes": agg.check_budgets(results.runs) + list(results.notes),
    }
    if not quick:  # --quick draws no figure
        issues[SKIPPED_FIGURES_TITLE] = []
    out = Output()
    for spec in paper.ENV_TABLES:
        md, tex, n = env_table(spec, cells, paper_dir)
        out.add(f"{spec.key}.md", md, f"{spec.title} (Markdown): suite beside paper", n)
        if not quick:
            out.add(f"{spec.key}.tex", tex, f"{spec.title} (LaTeX)", n)
    n_sel = len(results.selection)
    for key, fn, title in (("table3_skill_selection", skill_table, "Table III"), ("table4_selection_success", selection_table, "Table IV")):
        md, tex = fn(results.selection, paper_dir)
        out.add(f"{key}.md", md, f"{title} (Markdown), from {n_sel} selection file(s)", n_sel)
        if not quick:
            out.add(f"{key}.tex", tex, f"{title} (LaTeX)", n_sel)
    md, tex = real_robot_table(results, paper_dir)
    out.add("table5_real_robot.md", md, "Table V (Markdown): paper numbers, hardware only", 0)
    if not quick:
        out.add("table5_real_robot.tex", tex, "Table V (LaTeX)", 0)
    summ = summary_frame(cells, paper_dir)
    n_runs = len(results.runs)
    out.add("summary.md", summary_md(summ), "every cell (sweep, exp, env, budget) with the paper's value", n_runs)
    if not quick:
        out.add("summary.csv", summ.to_csv(index=False, float_format="%.4f", lineterminator="\n"), "every cell, machine-readable", n_runs)
    from adadex.analysis import beyond, claims, edit_policy_table

    claim_lines = claims.claims_frame(results, paper_dir)
    out.add("claims.md", claims.claims_md(claim_lines), "the paper's claims checked from these results (verdict per budget)",
            n_runs)
    if not quick:
        out.add("claims.csv", claim_lines.to_csv(index=False, lineterminator="\n"), "the claims, machine-readable", n_runs)
    beyond_runs = beyond.run_table(results)
    out.add("beyond_paper.md", beyond.table_md(beyond_runs, results), "Beyond the paper: sample efficiency of the new variants",
            len(beyond_runs))
    policy_runs = edit_policy_table.policy_runs(results)
    out.add("edit_policy.md", edit_policy_table.table_md(results, paper_dir=paper_dir),
            f"Beyond the paper: the edit policy `{edit_policy_table.EXP}` per env at sigma = 1, beside its baselines and the paper",
            len(policy_runs))
    from adadex.analysis import real_conditions

    out.add("real_conditions.md", real_conditions.table_md(results),
            "Beyond the paper, under a real robot's conditions: the edit policy on 8 envs x 5 seeds (held, pose estimate, "
            "final poses)", len(real_conditions.runs(results)))
    figs: list[tuple[str, str, int]] = []
    args_line = args_line or f"python -m adadex.analysis.tables --results {results_dir} --out {out_dir}" + (" --quick" if quick else "")

    def draw(folder: Path) -> None:
        """The figures, saved into the new set's folder; then the README that indexes them and lists those skipped."""
        if not quick:
            from adadex.analysis import figures

            skipped = issues[SKIPPED_FIGURES_TITLE]
            figs.extend(figures.all_figures(results, cells, folder, skipped))
            fig_dir = folder / figures.FIG_DIR
            figs.extend((p.relative_to(folder).as_posix(), f"Beyond the paper: success vs steps, new variants beside ours "
                         f"(reference {ref})", len(beyond_runs))
                        for p, ref in beyond.curves_figure(results, beyond_runs, fig_dir, skipped=skipped))
            if beyond_runs.empty:
                skipped.append("figures/beyond_curves*.png not drawn: no ok run in sweep beyond")
            for fname, desc, n, make in (
                    ("beyond_diagnosis_ours.png", "Diagnosis: ours at the CPU budgets (success, demo progress, contact rate)",
                     len(beyond_runs), lambda: beyond.diagnosis_figure(results, fig_dir)),
                    ("edit_policy_curves.png", "Beyond the paper: the edit policy's success vs steps beside the CEM search, "
                     "ours and the paper", len(policy_runs),
                     lambda: edit_policy_table.figure(results, fig_dir, paper_dir=paper_dir))):
                try:
                    path = make()
                except figures.FigureProblem as e:
                    skipped.append(figures.unreadable_note(e))
                    continue
                if path is None:
                    skipped.append(f"figures/{fname} not drawn: no run it draws was read")
                else:
                    figs.append((path.relative_to(folder).as_posix(), desc, n))
        out.files["README.md"] = _readme(args_line, results, out, figs, issues, sources=not all_runs)

    replace_set(out_dir, out.files, draw)
    return {"results": results, "cells": cells, "summary": summ, "claims": claim_lines, "issues": issues,
            "broken": list(results.broken), "files": sorted(list(out.files) + [p for p, _, _ in figs])}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m adadex.analysis.tables", description=__doc__.split("\n\n")[0])
    ap.add_argument("--results", default="results", help="results root (default: results)")
    ap.add_argument("--out", default="paper_tables/generated", help="output folder (default: paper_tables/generated)")
    ap.add_argument("--quick", action="store_true", help="print the per-cell table and write Markdown only")
    ap.add_argument("--strict-budget", action="store_true", help="refuse a cell with several budgets instead of splitting it")
    ap.add_argument("--all-runs", action="store_true",
                    help="read every run under --results (a trial's own folder, e.g. make run), not only the sweep "
                         "folders and budgets the tables declare (aggregate.TABLE_SOURCES)")
    a = ap.parse_args(argv)
    line = "python -m adadex.analysis.tables " + " ".join(argv if argv is not None else sys.argv[1:])
    if not Path(a.results).is_dir():  # a mistyped path must not replace the generated tables by paper-only ones
        print(f"error: --results {a.results}: no such folder (nothing written)", file=sys.stderr)
        return EXIT_REFUSED
    try:
        res = build(a.results, a.out, quick=a.quick, strict_budget=a.strict_budget, args_line=line.strip(),
                    all_runs=a.all_runs)
    except (agg.MixedBudgetError, OutputRefused) as e:
        print(f"error: {e}", file=sys.stderr)
        return EXIT_REFUSED
    except OSError as e:  # the previous set is whole: the new one was built aside
        print(f"error: writing --out {a.out} failed, the previous tables are kept: {e}", file=sys.stderr)
        return 1
    results, issues = res["results"], res["issues"]
    if results.empty:
        print(f"no results under {a.results}: tables show the paper's numbers only")
    else:
        print(f"read {len(results.runs)} runs {_run_counts(results)}, {len(results.selection)} selection file(s) from {a.results}")
    if a.quick:
        s = res["summary"]
        if not s.empty:
            print(s[["sweep", "exp", "env", "budget", "suite", "paper"]].to_string(index=False))
    for title, items in issues.items():
        if items and title != BROKEN_TITLE:  # broken files go to stderr, all of them
            print(f"{title}: {len(items)}")
            show = items if title == SKIPPED_TITLE else items[:20]  # every skipped folder / run, one line each
            for x in show:
                print(f"  {x}")
            if len(items) > len(show):
                print(f"  ... {len(items) - 20} more in {Path(a.out) / 'README.md'}")
    print(f"wrote {len(res['files'])} files to {a.out} (index: {Path(a.out) / 'README.md'})")
    for x in res["broken"]:  # every one, on stderr, after the writing: the exit code says the tables lack them
        print(f"broken: {x}", file=sys.stderr)
    return EXIT_BROKEN if res["broken"] else 0


if __name__ == "__main__":
    raise SystemExit(main())
