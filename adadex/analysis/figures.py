"""PNG figures from results: curriculum (zeta sweep), learning curves, ours vs paper bars, following vs mapping.

Deterministic: sorted inputs, Agg backend, fixed savefig metadata (no software/version/date stamps).
Each function returns a list of (relative path, description, number of runs used) and appends a
note to `notes` when it skips.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from adadex.analysis import aggregate as agg  # noqa: E402
from adadex.analysis import paper  # noqa: E402

FIG_DIR = "figures"
DPI = 110
SAVE_METADATA = {"Software": None}
REWARD_LABELS = {
    "ours": "trajectory following (ours)",
    "vividex": "trajectory mapping (ViViDex)",
    "vividex_curriculum": "trajectory mapping + curriculum",
    "ablation_no_traj": "no trajectory term",
    "ablation_no_contact": "no contact term",
    "ablation_no_height": "no height term",
    "ablation_full": "trajectory following, fixed pose",
    "direct": "direct (sigma = 1 from the start)",
}
Produced = list[tuple[str, str, int]]


def _style() -> None:
    plt.rcParams.update({"font.size": 9, "axes.grid": True, "grid.alpha": 0.3, "legend.fontsize": 8, "svg.hashsalt": "adadex"})


def _save(fig, out: Path, name: str) -> str:
    rel = f"{FIG_DIR}/{name}"
    (out / FIG_DIR).mkdir(parents=True, exist_ok=True)
    fig.savefig(out / rel, dpi=DPI, metadata=SAVE_METADATA)
    plt.close(fig)
    return rel


def _slug(s: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "-", str(s))


def _steps_scale(max_step: float) -> tuple[float, str]:
    if max_step >= 1e6:
        return 1e6, "environment steps (millions)"
    if max_step >= 1e4:
        return 1e3, "environment steps (thousands)"
    return 1.0, "environment steps"


def _mean_band(curves: list[pd.DataFrame], col: str, x: str = "step") -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """Mean and std (ddof=1) over seeds on the union of logged x, up to the shortest run's last x."""
    cs = [c[[x, col]].dropna() for c in curves if col in c.columns]
    cs = [c for c in cs if not c.empty]
    if not cs:
        return None
    end = min(float(c[x].iloc[-1]) for c in cs)
    grid = np.array(sorted({float(v) for c in cs for v in c[x] if float(v) <= end}))
    ys = np.stack([np.interp(grid, c[x].to_numpy(float), c[col].to_numpy(float)) for c in cs])
    mean = ys.mean(axis=0)
    std = ys.std(axis=0, ddof=agg.STD_DDOF) if len(cs) > agg.STD_DDOF else np.zeros_like(mean)
    return grid, mean, std


def _curriculum_lines(g: pd.DataFrame) -> list[tuple[str, str, bool]]:
    """(exp, label, direct) per exp of one figure, zeta ascending then direct, labelled from the config."""
    lines = []
    for exp, ge in g.groupby("exp", sort=True):
        direct = bool((ge["curriculum_mode"] == "direct").all())
        zeta = float(ge["zeta"].iloc[0])
        lines.append((exp, "direct ($\\sigma$ = 1 from the start)" if direct else f"$\\zeta$ = {zeta:g}", direct, zeta))
    lines.sort(key=lambda t: (t[2], t[3] if np.isfinite(t[3]) else 0.0, t[0]))
    counts = pd.Series([lab for _, lab, _, _ in lines]).value_counts()
    return [(exp, lab + (f" [{exp}]" if counts[lab] > 1 else ""), direct) for exp, lab, direct, _ in lines]


def _curves_for(results: agg.Results, rows: pd.DataFrame) -> list[tuple[pd.Series, pd.DataFrame]]:
    out = []
    for _, r in rows.iterrows():
        c = agg.load_curve(results.root / r["run_dir"])
        if c is not None:
            out.append((r, c))
    return out


def _ref_suffix(runs: pd.DataFrame, sweep: str, budget: str, reference: str) -> str:
    """File-name suffix naming the reference version, only when one (sweep, budget) holds several."""
    sel = runs[(runs["sweep"] == sweep) & (runs["budget"] == budget)]
    return f"_{_slug(str(reference))}" if sel["reference"].nunique() > 1 else ""


def curriculum_figure(results: agg.Results, out: Path, notes: list[str]) -> Produced:
    """Success rate and sigma vs steps per zeta and direct training; sugar_pose1 / sugar_pose2 panels."""
    cur = agg.curriculum_runs(results.ok)
    if cur.empty:
        notes.append(f"curriculum figure skipped: it draws sweep {paper.CURRICULUM_SWEEP} "
                     f"({agg.sweep_folder(results.root, paper.CURRICULUM_SWEEP)}); no run read on sugar_pose1/sugar_pose2 "
                     "has a config.yaml that says the following reward with the curriculum or direct training")
        return []
    # prefer the curriculum sweep; a zeta run in another sweep is a different protocol
    if (cur["sweep"] == paper.CURRICULUM_SWEEP).any():
        cur = cur[cur["sweep"] == paper.CURRICULUM_SWEEP]
    produced: Produced = []
    for (sweep, budget, reference), g in cur.groupby(["sweep", "budget", "reference"], sort=True):
        lines = _curriculum_lines(g)
        if len(lines) < 2 and sweep != paper.CURRICULUM_SWEEP:
            continue  # one curriculum run type in another sweep (e.g. ours in main_table) compares nothing
        rsuf = _ref_suffix(cur, sweep, budget, reference)
        labels = {exp: lab for exp, lab, _ in lines}
        exps = [exp for exp, _, _ in lines]
        is_direct = {exp: d for exp, _, d in lines}
        zetas = [e for e in exps if not is_direct[e]]
        cmap = plt.get_cmap("viridis")
        colors = {e: cmap(i / max(1, len(zetas) - 1) * 0.85) for i, e in enumerate(zetas)}
        colors.update({e: "black" for e in exps if is_direct[e]})
        data = {}
        max_step = 1.0
        for (exp, env), ge in g.groupby(["exp", "env"], sort=True):
            pairs = _curves_for(results, ge)
            if pairs:
                data[(exp, env)] = pairs
                max_step = max(max_step, max(float(c["step"].max()) for _, c in pairs))
        if not data:
            notes.append(f"curriculum figure skipped for sweep {sweep} ({agg.sweep_folder(results.root, sweep)}, budget "
                         f"{budget}): runs have no curve.csv or events")
            continue
        scale, xlabel = _steps_scale(max_step)
        _style()
        fig, axes = plt.subplots(2, 2, figsize=(10, 6.5), sharex="col", squeeze=False)
        n_used = 0
        for j, env in enumerate(paper.CURRICULUM_ENVS):
            ax_s, ax_g = axes[0, j], axes[1, j]
            for exp in exps:
                pairs = data.get((exp, env))
                if not pairs:
                    continue
                n_used += len(pairs)
                curves = [c for _, c in pairs]
                label = labels[exp] + f" (n={len(curves)})"
                ls = "--" if is_direct[exp] else "-"
                for ax, col, f in ((ax_s, "success_rate", 100.0), (ax_g, "sigma", 1.0)):
                    mb = _mean_band(curves, col)
                    if mb is None:
                        continue
                    x, m, s = mb
                    ax.plot(x / scale, m * f, ls, color=colors[exp], label=label, lw=1.5)
                    ax.fill_between(x / scale, (m - s) * f, (m + s) * f, color=colors[exp], alpha=0.15, lw=0)
                if is_direct[exp]:
                    continue
                hits = [agg.sigma_reached_1(r, c) for r, c in pairs]
                hits = [h for h in hits if np.isfinite(h)]
                if hits:
                    hx = float(np.mean(hits))
                    mb = _mean_band(curves, "success_rate")
                    if mb is not None:
                        ax_s.plot([hx / scale], [np.interp(hx, mb[0], mb[1]) * 100.0], "o", color=colors[exp], ms=7, mec="white")
                    ax_g.plot([hx / scale], [1.0], "o", color=colors[exp], ms=7, mec="white")
            obj, pose = env.split("_pose")
            ax_s.set_title(f"{paper.OBJECT_LABELS.get(obj, obj)}, pose {pose}")
            ax_s.set_ylabel("success rate (%)")
            ax_s.set_ylim(-3, 103)
            ax_g.set_ylabel("pose noise $\\sigma$")
            ax_g.set_ylim(-0.03, 1.05)
            ax_g.set_xlabel(xlabel)
            if ax_s.lines:
                ax_s.legend(loc="lower right")
        fig.suptitle(
            f"Curriculum: success rate and $\\sigma$ vs steps per $\\zeta$, and direct training\n"
            f"sweep {sweep}, budget {budget}, reference {reference}; line = mean over seeds, band = $\\pm$1 std; "
            f"dot = mean step where $\\sigma$ reaches 1",
            fontsize=9,
        )
        fig.tight_layout()
        name = f"curriculum_{_slug(sweep)}_{_slug(budget)}{rsuf}.png"
        produced.append((_save(fig, out, name), f"curriculum figure (sweep {sweep}, budget {budget}, reference {reference})", n_used))
    if not produced:
        found = ", ".join(f"{e} in {w}" for e, w in sorted(set(zip(cur["exp"], cur["sweep"]))))
        notes.append(f"curriculum figure skipped: it draws sweep {paper.CURRICULUM_SWEEP} (python run.py -m "
                     f"+sweep={paper.CURRICULUM_SWEEP}), folder {agg.sweep_folder(results.root, paper.CURRICULUM_SWEEP)}, "
                     "which has no runs with curves; the other following-reward "
                     f"curriculum runs found ({found}) are one run type per sweep, nothing to compare")
    return produced


def learning_curves(results: agg.Results, out: Path, notes: list[str]) -> Produced:
    """Per sweep and budget: success rate vs steps, one panel per env, one line per exp."""
    ok = results.ok
    produced: Produced = []
    if ok.empty:
        notes.append("learning curves skipped: no successful runs")
        return produced
    for (sweep, budget, reference), g in ok.groupby(["sweep", "budget", "reference"], sort=True):
        rsuf = _ref_suffix(ok, sweep, budget, reference)
        envs = [e for e in paper.ENVS if e in set(g["env"])] + sorted(set(g["env"]) - set(paper.ENVS))
        exps = sorted(set(g["exp"]))
        data, tests = {}, {}
        max_step = 1.0
        for (exp, env), ge in g.groupby(["exp", "env"], sort=True):
            pairs = _curves_for(results, ge)
            if pairs:
                data[(exp, env)] = [c for _, c in pairs]
                max_step = max(max_step, max(float(c["step"].max()) for _, c in pairs))
            tcs = [t for t in (agg.load_test_curve(results.root / r) for r in ge["run_dir"]) if t is not None]
            if tcs:  # eval.at_checkpoints: the deterministic test at every checkpoint, one marker per run and test
                tests[(exp, env)] = tcs
        if not data:
            notes.append(f"learning curves skipped for {sweep} ({agg.sweep_folder(results.root, sweep)}, budget {budget}): "
                         "no curve.csv or events")
            continue
        scale, xlabel = _steps_scale(max_step)
        ncols = min(4, len(envs))
        nrows = math.ceil(len(envs) / ncols)
        _style()
        fig, axes = plt.subplots(nrows, ncols, figsize=(max(3.2 * ncols, 6.0), 2.8 * nrows + 1.0), squeeze=False, sharey=True)
        cmap = plt.get_cmap("tab10")
        colors = {e: cmap(i % 10) for i, e in enumerate(exps)}
        n_used = 0
        for i, env in enumerate(envs):
            ax = axes[i // ncols, i % ncols]
            for exp in exps:
                curves = data.get((exp, env))
                if not curves:
                    continue
                mb = _mean_band(curves, "success_rate")
                if mb is None:
                    continue
                n_used += len(curves)
                x, m, s = mb
                ax.plot(x / scale, m * 100, color=colors[exp], lw=1.4, label=exp)
                ax.fill_between(x / scale, (m - s) * 100, (m + s) * 100, color=colors[exp], alpha=0.15, lw=0)
                for tc in tests.get((exp, env), []):
                    ax.plot(tc["step"] / scale, tc["test_success_rate"] * 100, "o", ms=3.5, mfc="none",
                            color=colors[exp], alpha=0.9)
            ax.set_title(env)
            ax.set_ylim(-3, 103)
            if i % ncols == 0:
                ax.set_ylabel("success rate (%)")
            if i // ncols == nrows - 1:
                ax.set_xlabel(xlabel)
        for k in range(len(envs), nrows * ncols):
            axes[k // ncols, k % ncols].set_visible(False)
        handles = [plt.Line2D([], [], color=colors[e], lw=2) for e in exps]
        fig.legend(handles, exps, loc="lower center", ncol=min(len(exps), 6), frameon=False)
        marks = "\ncircles = the deterministic test at each checkpoint (eval.at_checkpoints), one per run" if tests else ""
        fig.suptitle(f"Training success rate per env (sweep {sweep}, budget {budget}, reference {reference})\n"
                     f"line = mean over seeds, band = $\\pm$1 std{marks}", fontsize=9)
        fig.tight_layout(rect=(0, 0.07, 1, 1))
        name = f"curves_{_slug(sweep)}_{_slug(budget)}{rsuf}.png"
        produced.append((_save(fig, out, name), f"learning curves per env and method (sweep {sweep}, budget {budget}, "
                         f"reference {reference})", n_used))
    return produced


def bars_ours_vs_paper(cells: pd.DataFrame, out: Path, notes: list[str], root: Path | None = None) -> Produced:
    """For Tables I and II: 'ours' test success per env (mean +/- std over seeds) beside the paper's number."""
    produced: Produced = []
    for spec in paper.ENV_TABLES:
        sel = cells[(cells["sweep"] == spec.sweep) & (cells["exp"] == spec.ours_exp) & (cells["n"] > 0)]
        if sel.empty:
            notes.append(f"bar chart for {spec.title} skipped: no '{spec.ours_exp}' runs in sweep {spec.sweep} "
                         f"({agg.sweep_folder(root, spec.sweep)})")
            continue
        ref = paper.env_table(spec)
        for (budget, reference), g in sel.groupby(["budget", "reference"], sort=True):
            rsuf = _ref_suffix(sel.assign(sweep=spec.sweep), spec.sweep, budget, reference)
            by_env = {r.env: r for r in g.itertuples()}
            labels = list(paper.ENVS) + ["avg"]
            ours_m = [by_env[e].mean_pct if e in by_env else np.nan for e in paper.ENVS]
            ours_s = [by_env[e].std_pct if e in by_env else np.nan for e in paper.ENVS]
            present = [m for m in ours_m if np.isfinite(m)]
            ours_m.append(float(np.mean(present)) if present else np.nan)
            ours_s.append(np.nan)
            pap = [ref.get((spec.ours_exp, e), np.nan) for e in labels]
            x = np.arange(len(labels))
            _style()
            fig, ax = plt.subplots(figsize=(9, 3.8))
            m_arr, s_arr = np.array(ours_m, dtype=float), np.array(ours_s, dtype=float)
            ax.bar(x - 0.2, np.nan_to_num(m_arr), 0.4, label="ours (this suite), mean +/- std over seeds", color="tab:blue")
            has = np.isfinite(s_arr) & np.isfinite(m_arr)
            if has.any():
                ax.errorbar(x[has] - 0.2, m_arr[has], yerr=s_arr[has], fmt="none", ecolor="black", capsize=3)
            ax.bar(x + 0.2, pap, 0.4, label=f"ours (paper, {spec.title})", color="tab:gray")
            for xi, e in enumerate(paper.ENVS):
                if e in by_env:
                    top = np.nan_to_num(by_env[e].mean_pct) + np.nan_to_num(by_env[e].std_pct)
                    ax.annotate(f"n={by_env[e].n}", (xi - 0.2, min(top, 100) + 1.5), ha="center", va="bottom", fontsize=7)
                else:
                    ax.annotate("no runs", (xi - 0.2, 1.5), ha="center", va="bottom", fontsize=7, rotation=90)
            ax.set_xticks(x)
            ax.set_xticklabels([lab.replace("_pose", "\npose ") for lab in labels])
            ax.set_ylabel("test success rate (%)")
            ax.set_ylim(0, 110)
            ax.legend(loc="upper left", fontsize=7)
            ax.set_title(f"{spec.title}: ours vs paper per env (sweep {spec.sweep}, budget {budget}, reference {reference}; "
                         "avg = mean of env means)", fontsize=9)
            fig.tight_layout()
            name = f"bars_ours_vs_paper_{spec.key}_{_slug(budget)}{rsuf}.png"
            produced.append((_save(fig, out, name), f"ours vs paper per env, {spec.title} (budget {budget}, reference {reference})",
                             int(g["n"].sum())))
    return produced


def following_vs_mapping(results: agg.Results, out: Path, notes: list[str]) -> Produced:
    """Fingertip distance to the demo's pre-grasp frame and object height over episode steps, one line per reward."""
    ok = results.ok
    traces = []
    for _, r in ok.iterrows():
        t = agg.load_trace(results.root / r["run_dir"])
        if t is not None:
            traces.append((r, t))
    if not traces:
        read = ", ".join(agg.sweep_folder(results.root, w) for w in sorted(set(ok["sweep"]))) or "no sweep folder"
        notes.append(f"trajectory following vs mapping figure skipped: no episode_trace.csv in any run read ({read})")
        return []
    produced: Produced = []
    envs = sorted({r["env"] for r, _ in traces}, key=lambda e: (e != "sugar_pose2", e))
    for env in envs:
        group: dict[tuple[str, str, str], list[pd.DataFrame]] = {}
        for r, t in traces:
            if r["env"] == env:
                group.setdefault((r["exp"], r["sweep"], r["budget"], r["reference"]), []).append(t)
        keys = sorted(group, key=lambda k: (k[0] != "ours", not k[0].startswith("vividex"), k))
        multi_src = len({(k[1], k[2], k[3]) for k in keys}) > 1
        _style()
        fig, (ax_d, ax_h) = plt.subplots(1, 2, figsize=(10, 3.8))
        cmap = plt.get_cmap("tab10")
        for i, k in enumerate(keys):
            exp, sweep, budget, reference = k
            label = REWARD_LABELS.get(exp, exp) + (f" [{sweep}, {budget}, ref {reference}]" if multi_src else "") + \
                f" (n={len(group[k])})"
            for ax, col in ((ax_d, "fingertip_dist_pregrasp"), (ax_h, "obj_height")):
                mb = _mean_band(group[k], col)
                if mb is None:
                    continue
                x, m, s = mb
                ax.plot(x, m, color=cmap(i % 10), lw=1.6, label=label)
                ax.fill_between(x, m - s, m + s, color=cmap(i % 10), alpha=0.15, lw=0)
        ax_d.set_ylabel("sum of fingertip distances\nto pre-grasp frame (m)")
        ax_h.set_ylabel("object height (m)")
        for ax in (ax_d, ax_h):
            ax.set_xlabel("episode step")
        ax_d.legend(loc="best")
        srcs = sorted({f"{k[1]}/{k[2]}/ref {k[3]}" for k in keys})
        fig.suptitle(f"Trajectory following vs mapping on {env} (sweep/budget/reference: {', '.join(srcs)}); mean over seeds, "
                     "band = +/- 1 std", fontsize=9)
        fig.tight_layout()
        name = f"following_vs_mapping_{_slug(env)}.png"
        produced.append((_save(fig, out, name), f"trajectory following vs mapping, {env}", sum(len(v) for v in group.values())))
    return produced


def all_figures(results: agg.Results, cells: pd.DataFrame, out: Path, notes: list[str]) -> Produced:
    produced: Produced = []
    produced += curriculum_figure(results, out, notes)
    produced += learning_curves(results, out, notes)
    produced += bars_ours_vs_paper(cells, out, notes, results.root)
    produced += following_vs_mapping(results, out, notes)
    return produced
