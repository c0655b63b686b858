"""The "Beyond the paper" table and curves: sample efficiency of each variant of results/<sweep>/ (default "beyond").

Per run: steps to the first successful episode (training), steps to 80 % success and the final test
success. Every simulated control step counts: a variant built on an edit search (`pretrain_steps` in its
metrics) is charged the search's steps too, and its curve is shifted by them.

Two 80 % measures, because the variants are evaluated differently while they learn:
- "test": the edit search tests its current edit on held-out poses after every generation, so the first
  step with test success >= 0.8 is known; PPO runs are tested once, at the end ("<= N" when that test
  reached 0.8, "-" otherwise).
- "train": the first curve row whose training episodes succeed >= 80 % (PPO: its stochastic policy;
  the search: its sampled population, a lower bound on what its mean edit does), pooled over >= 20 episodes.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd

from adadex.analysis import aggregate as agg
from adadex.analysis import run_curves

SWEEP = "beyond"
# display order and labels; anything else found in the sweep is listed after these
LABELS = {
    "ours_fixed": "ours (paper), fixed pose",
    "ours": "ours (paper), curriculum",
    "demo_edit": "edit search (CEM), fixed pose",
    "demo_edit_best": "edit search (CEM), fixed pose, best held-out generation",
    "demo_edit_oc": "edit search (CEM), object-centric, sigma = 1",
    "residual_edit_oc": "edit search + residual PPO (success reward, lr 3e-4), object-centric, sigma = 1",
    "residual_edit_oc_lowlr": "edit search + residual PPO (success reward, lr 5e-5), object-centric, sigma = 1",
    "residual_edit_oc_dense": "edit search + residual PPO (paper's dense reward; rejected), sigma = 1",
    "edit_policy": "edit policy (PPO, one pose-conditioned edit per episode), object-centric, sigma = 1",
    "edit_policy_yaw": "edit policy + grasp yaw (the hand turned about the object's axis), object-centric, sigma = 1",
    "edit_policy_yaw_residual": "edit policy + grasp yaw, then residual PPO in closed loop (success reward), sigma = 1",
    "baseline_zero": "zero action (edit policy: the shipped grasp moved with the object, no edit), sigma = 1",
    "baseline_random": "uniform random action (edit policy: a random edit in its box), sigma = 1",
}
MIN_EPISODES = 20  # the "80 % train" rate is taken over windows of at least this many training episodes


def _first_step(curve: pd.DataFrame | None, col: str, threshold: float, strict: bool = False,
                min_episodes: int = 1) -> float:
    """First curve step where `col` exceeds (strict) / reaches `threshold`. With min_episodes > 1 the rate
    is pooled over the shortest window of rows ending there that holds >= min_episodes episodes (a PPO row
    holds the 1-5 episodes of one 256-frame batch, too few to call a rate)."""
    if curve is None or col not in curve.columns:
        return math.nan
    v = pd.to_numeric(curve[col], errors="coerce").fillna(0.0).to_numpy()
    if min_episodes > 1 and "episodes" in curve.columns:
        eps = pd.to_numeric(curve["episodes"], errors="coerce").fillna(0.0).to_numpy()
        succ, pooled = v * eps, np.full(len(v), np.nan)
        lo, s_sum, e_sum = 0, 0.0, 0.0
        for i in range(len(v)):
            s_sum, e_sum = s_sum + succ[i], e_sum + eps[i]
            while lo < i and e_sum - eps[lo] >= min_episodes:
                s_sum, e_sum, lo = s_sum - succ[lo], e_sum - eps[lo], lo + 1
            if e_sum >= min_episodes:
                pooled[i] = s_sum / e_sum
        v = pooled
    hit = curve["step"].to_numpy()[(v > threshold) if strict else (v >= threshold)]
    return float(hit[0]) if len(hit) else math.nan


def run_table(results: agg.Results, sweep: str = SWEEP) -> pd.DataFrame:
    """One row per ok run of `sweep`: exp, env, seed, steps (incl. pretrain), first success, 80 % steps, test."""
    import json

    rows = []
    ok = results.ok
    for r in ok[ok["sweep"] == sweep].itertuples():
        run_dir = results.root / r.run_dir
        m = json.loads((run_dir / "metrics.json").read_text())
        pre = float(m.get("pretrain_steps") or 0)
        curve = run_curves.load_curve(run_dir)
        first = m.get("first_success_step")  # the edit search records it exactly
        first = float(first) if first is not None else _first_step(curve, "success_rate", 0.0, strict=True) + pre
        if m.get("pretrain_first_success_step") is not None:  # the search this run builds on succeeded first
            first = min(float(m["pretrain_first_success_step"]), first) if not math.isnan(first) else float(m["pretrain_first_success_step"])
        test80 = m.get("steps_to_test_80")
        if test80 is not None:
            test80_text = _k(float(test80) + pre)
        elif m.get("test_success_rate") is not None and float(m["test_success_rate"]) >= 0.8:
            test80_text = "<= " + _k(float(m["total_steps"]) + pre)
        else:
            test80_text = "-"
        train80 = _first_step(curve, "success_rate", 0.8, min_episodes=MIN_EPISODES) + pre
        if m.get("baseline_policy"):  # a baseline trains nothing: its one curve row is its test
            first = train80 = float("nan")
        retest = m.get("retest") if isinstance(m.get("retest"), dict) else {}
        rows.append({
            "exp": r.exp, "env": r.env, "seed": int(r.seed), "budget": r.budget,
            "reference": r.reference, "git_commit": r.git_commit, "test_commit": r.test_commit,
            "dirty": bool(r.dirty), "before_history_fix": bool(r.before_history_fix), "fixed_pose": bool(r.fixed_pose),
            "selected_on_test": bool(r.selected_on_test), "test_cases": r.test_cases,
            "retested": bool(retest.get("commit")), "heldout_counted": bool(m.get("heldout_steps_counted")),
            "total_steps": float(m["total_steps"]) + pre, "pretrain_steps": pre,
            "first_success_step": first, "steps_to_80_test": test80_text, "steps_to_80_train": train80,
            "test_success_rate": float(m["test_success_rate"]), "test_sigma": m.get("test_sigma", m.get("eval_sigma")),
            "test_episodes": int(m.get("test_episodes", 0)),
        })
    return pd.DataFrame(rows)


def _save(fig, out: Path, name: str) -> Path:
    """out/name through the figures module's check and deterministic save (figures.FigureProblem if unreadable)."""
    from adadex.analysis.figures import save_checked

    return save_checked(fig, out / name)


def _order(exps) -> list[str]:
    known = [e for e in LABELS if e in set(exps)]
    return known + sorted(set(exps) - set(known))


def _rank(exp: str) -> tuple[int, str]:
    return (list(LABELS).index(exp) if exp in LABELS else len(LABELS), exp)


def _k(x: float) -> str:
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "-"
    return f"{x / 1e3:.1f}k" if x < 1e4 else f"{x / 1e3:.0f}k"


def caption(runs: pd.DataFrame, results: agg.Results | None = None) -> str:
    """The table's caption: what the columns count, budgets, reference versions, the tags used."""
    budgets = ", ".join(f"`{b}`" for b in sorted(set(runs["budget"])))
    refs = ", ".join(sorted({str(r) for r in runs["reference"]})) if "reference" in runs.columns else "unknown"

    legend = agg.tags_legend([agg.run_tags(g) for _, g in runs.groupby(["env", "exp"])]) if "dirty" in runs.columns else ""
    where = f"`{results.root.as_posix()}/{SWEEP}/`" if results is not None else f"`results/{SWEEP}/`"
    return (f"**Beyond the paper: steps and final test per variant** (sweep `{SWEEP}`, {where}; budgets {budgets}; robot "
            f"reference {refs}; the project's 2-core CPU VM). steps used = every simulated control step that influences "
            "the result: training rollouts, the held-out tests where they select the tested edit (best held-out generation), "
            "and for the residual rows the search they start from; the final test's own episodes are not counted. first "
            "success / 80 % train: training episodes; 80 % test: the first generation whose mean edit reached 80 % on the "
            "10 held-out episodes (PPO: '<= N' when its final test did); test success = final test, mean +- sd over "
            "seeds; test episodes (cases) = episodes per seed and the distinct initial poses among them (1 at sigma 0). "
            "Full commits per row: the Provenance list below." + (f" {legend}." if legend else "")) + "\n\n"


def provenance_md(runs: pd.DataFrame) -> str:
    """Per (env, variant): the full commits that made the runs and, where re-tested, that ran the final tests."""
    lines = ["", "**Provenance** (full commit of the code that made each row; `-dirty` = uncommitted changes; "
             "tested at = the commit of a later re-test, `retest` in metrics.json):", ""]
    for (env, exp), g in sorted(runs.groupby(["env", "exp"]), key=lambda kv: (kv[0][0], _rank(kv[0][1]))):
        made = ", ".join(sorted({str(c) for c in g["git_commit"]}))
        tested = sorted({str(c) for c, r in zip(g["test_commit"], g["retested"]) if r})
        lines.append(f"- {env}, `{exp}`: made at {made}" + (f"; tested at {', '.join(tested)}" if tested else ""))
    return "\n".join(lines) + "\n"


def table_md(runs: pd.DataFrame, results: agg.Results | None = None) -> str:
    """Markdown: caption, then per env and variant: seeds, median steps to first success / 80 %, test success
    mean +- std, test sigma and cases, reference version and provenance tags; then the commits per row."""
    if runs.empty:
        where = agg.sweep_folder(results.root if results is not None else None, SWEEP)
        return (f"_No runs in the beyond-the-paper sweep `{SWEEP}` ({where}) yet "
                "(`python run.py -m +sweep=beyond budget=search`)._\n")
    head = ["env", "variant", "seeds", "steps used", "first success (median)", "80 % test (per seed)",
            "80 % train (median)", "test success", "test sigma", "test episodes (cases)", "reference", "tags"]
    lines = [caption(runs, results).rstrip("\n"), "", "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for env in sorted(runs["env"].unique()):
        sub = runs[runs["env"] == env]
        for exp in _order(sub["exp"].unique()):
            g = sub[sub["exp"] == exp].sort_values("seed")
            s = g["test_success_rate"]
            std = f" +- {100 * s.std(ddof=1):.0f}" if len(s) > 1 else ""
            firsts = g["first_success_step"]
            n_first = int(firsts.notna().sum())
            first = _k(float(firsts.median())) if n_first else "-"
            if 0 < n_first < len(g):
                first += f" ({n_first}/{len(g)} seeds)"
            tr = g["steps_to_80_train"]
            train = _k(float(tr.median())) if tr.notna().all() else (f"{_k(float(tr.median()))} ({int(tr.notna().sum())}/{len(g)})"
                                                                     if tr.notna().any() else "-")
            eps = sorted({int(e) for e in g["test_episodes"]})
            cases = sorted({int(c) for c in g["test_cases"] if c is not None and c == c}) if "test_cases" in g else []
            ep_text = "/".join(str(e) for e in eps) + (f" ({'/'.join(str(c) for c in cases)})" if cases else "")
            lines.append("| " + " | ".join([
                env, LABELS.get(exp, exp), str(len(g)), _k(float(g["total_steps"].median())), first,
                ", ".join(g["steps_to_80_test"]), train, f"{100 * s.mean():.0f}{std} %", str(g["test_sigma"].iloc[0]),
                ep_text, ", ".join(sorted({str(r) for r in g["reference"]})) if "reference" in g else "-",
                agg.run_tags(g) if "dirty" in g else "",
            ]) + " |")
    return "\n".join(lines) + "\n" + (provenance_md(runs) if "git_commit" in runs.columns else "")


BASELINE_EXPS = ("baseline_zero", "baseline_random")  # they train nothing: drawn as the level of their test


def curves_figure(results: agg.Results, runs: pd.DataFrame, out: Path, name: str = "beyond_curves.png",
                  skipped: list[str] | None = None) -> list[tuple[Path, str]]:
    """Success vs environment steps (log scale), one panel per env and one figure per reference version: training
    success of every variant (one thin line per seed), the edit search's held-out test (dashed), the baselines' test
    as levels (dash-dot). Returns (path, reference) per figure saved; a figure that cannot be read goes to `skipped`
    (figures.FigureProblem; raised when `skipped` is None)."""
    from adadex.analysis.figures import FigureProblem, _figure_legend, _slug, _steps_text, plt, unreadable_note

    if runs.empty:
        return []
    from matplotlib.ticker import FuncFormatter, NullFormatter

    ok = results.ok
    paths = []
    refs = sorted(runs["reference"].astype(str).unique())
    for ref in refs:
        rr = runs[runs["reference"].astype(str) == ref]
        exps = _order(rr["exp"].unique())
        cmap = plt.get_cmap("tab10" if len(exps) <= 10 else "tab20")  # tab20's pairs of one hue read as one variant
        colors = {e: cmap(i % cmap.N) for i, e in enumerate(exps)}
        envs = sorted(rr["env"].unique())
        ncols = min(4, len(envs))
        nrows = -(-len(envs) // ncols)
        fig, axes = plt.subplots(nrows, ncols, figsize=(5.2 * ncols, 3.6 * nrows + 2.2), squeeze=False, sharex=True,
                                 layout="constrained")
        for ax in axes.flat[len(envs):]:
            ax.set_visible(False)
        for ax, env in zip(axes.flat, envs):
            sub = ok[(ok["sweep"] == SWEEP) & (ok["env"] == env) & (ok["reference"].astype(str) == ref)]
            for exp in _order(sub["exp"].unique()):
                c, lab = colors[exp], LABELS.get(exp, exp)
                rows = rr[(rr["exp"] == exp) & (rr["env"] == env)]
                if exp in BASELINE_EXPS:
                    ax.axhline(float(rows["test_success_rate"].mean()), color=c, ls="-.", lw=1.0, label=lab + " (test)")
                    continue
                for j, r in enumerate(sub[sub["exp"] == exp].itertuples()):
                    curve = run_curves.load_curve(results.root / r.run_dir)
                    if curve is None:
                        continue
                    pre = float(rows[rows["seed"] == r.seed]["pretrain_steps"].iloc[0])
                    x = (curve["step"] + pre) / 1e3
                    y = pd.to_numeric(curve["success_rate"], errors="coerce").rolling(3, min_periods=1).mean()
                    ax.plot(x, y, color=c, lw=1.0, alpha=0.8, label=lab + " (train)" if j == 0 else None)
                    if "test_success_rate" in curve.columns:
                        ax.plot(x, pd.to_numeric(curve["test_success_rate"], errors="coerce"), color=c, lw=0.8, ls="--",
                                alpha=0.7, label=lab + " (held-out test)" if j == 0 else None)
            ax.set_title(env)
            ax.set_xscale("log")  # the searches succeed within thousands of steps, the paper's method runs 240k
            ax.xaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))  # 1, 10, 100: no 3x10^1 minor labels
            ax.xaxis.set_minor_formatter(NullFormatter())
            ax.tick_params(labelbottom=True)  # every panel keeps its step labels (sharex hides all but the last row's)
            ax.set_xlabel("env steps (thousands, log scale)")
            ax.set_ylabel("success rate")
            ax.set_ylim(-0.03, 1.03)
            ax.grid(alpha=0.3)
        _figure_legend(fig, axes, ncol=2)
        fig.suptitle(f"Beyond the paper: success vs steps, new variants beside ours (sweep {SWEEP}, reference {ref}; "
                     f"{_steps_text(rr)}, every simulated control step counted)", fontsize=11)
        fname = name if len(refs) == 1 else name.replace(".png", f"_{_slug(ref)}.png")
        try:
            paths.append((_save(fig, out, fname), ref))
        except FigureProblem as e:
            if skipped is None:
                raise
            skipped.append(unreadable_note(e))
    return paths


def diagnosis_figure(results: agg.Results, out: Path, name: str = "beyond_diagnosis_ours.png") -> Path | None:
    """The paper's method at the CPU budgets, every run of exp ours / ours_fixed in the sweeps read (`make tables`:
    aggregate.TABLE_SOURCES; the learning checks under results/diagnosis/ are not read): training success, demo
    progress and contact rate vs steps, one row per (sweep, budget, reference) (why it does not succeed)."""
    from adadex.analysis.figures import _steps_text, plt

    ok = results.ok
    sel = ok[ok["exp"].isin(["ours", "ours_fixed"])]
    groups = []
    for key, g in sel.groupby(["sweep", "budget", "reference"], sort=True):
        curves = [(r, run_curves.load_curve(results.root / r.run_dir)) for r in g.itertuples()]
        curves = [(r, c) for r, c in curves if c is not None]
        if curves:
            groups.append((key, g, curves))
    if not groups:
        return None
    fig, axes = plt.subplots(len(groups), 3, figsize=(15, 2.9 * len(groups) + 0.8), squeeze=False, layout="constrained")
    cols = (("success_rate", "training success rate"), ("demo_progress", "demo progress (best k / T)"),
            ("contact_rate", "contact rate (thumb + 2 fingers)"))
    for row, ((sweep, budget, ref), g, curves) in zip(axes, groups):
        for r, curve in curves:
            label = f"{r.exp} {r.env} seed {r.seed}"
            for ax, (col, _) in zip(row, cols):
                if col in curve.columns:
                    y = pd.to_numeric(curve[col], errors="coerce").rolling(10, min_periods=1).mean()
                    ax.plot(curve["step"] / 1e3, y, lw=1.0, label=label)
        for ax, (_, title) in zip(row, cols):
            ax.set_title(f"{title}\n{sweep}, {budget} ({_steps_text(g)}), ref {ref}", fontsize=8)
            ax.set_xlabel("env steps (thousands)")
            ax.grid(alpha=0.3)
        row[0].set_ylim(-0.03, 1.03)
        row[-1].legend(fontsize=6.5, loc="upper left", bbox_to_anchor=(1.02, 1.0))
    fig.suptitle(f"Diagnosis: the paper's method (ours, from scratch) at the CPU budgets ({_steps_text(sel)}), one row per "
                 "sweep, budget and reference; rolling mean of 10 logged batches", fontsize=10)
    return _save(fig, out, name)


def main(argv: list[str] | None = None) -> int:
    import argparse

    ap = argparse.ArgumentParser(prog="python -m adadex.analysis.beyond", description=__doc__.split("\n\n")[0])
    ap.add_argument("--results", default="results")
    ap.add_argument("--out", default="paper_tables/generated", help="folder for beyond_paper.md and figures/")
    a = ap.parse_args(argv)
    results = agg.load_results(a.results)
    runs = run_table(results)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    md = table_md(runs, results)
    (out / "beyond_paper.md").write_text(md, encoding="utf-8")
    figs = [p for p, _ in curves_figure(results, runs, out / "figures")] + [diagnosis_figure(results, out / "figures")]
    print(md)
    for fig in figs:
        if fig is not None:
            print(f"figure: {fig}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
