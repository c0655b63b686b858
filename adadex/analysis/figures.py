"""PNG figures from results: curriculum (zeta sweep), learning curves, ours vs paper bars, following vs mapping.

Deterministic: sorted inputs, Agg backend, fixed savefig metadata (no software/version/date stamps).
Each function returns a list of (relative path, description, number of runs used) and appends a
note to `notes` when it skips.
"""

from __future__ import annotations

import io
import math
import re
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from adadex.analysis import aggregate as agg  # noqa: E402
from adadex.analysis import paper, run_curves  # noqa: E402
from adadex.envs.spec import SUCCESS_LIFT as SUCCESS_LIFT_M  # noqa: E402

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
    plt.rcParams.update({"font.size": 9, "axes.grid": True, "grid.alpha": 0.3, "legend.fontsize": 8, "svg.hashsalt": "adadex",
                         "axes.formatter.useoffset": False})  # an offset (+1.88e-4) hides the values read off an axis


class FigureProblem(ValueError):
    """A figure a reader cannot read (see figure_problems): it is not saved, and the index lists it as skipped."""


def _has_data(ax) -> bool:
    """Something drawn from data: a line or marker with a finite point, a non-empty collection, a visible bar."""
    for line in ax.lines:
        xy = np.asarray(line.get_xydata(), dtype=float)
        if xy.size and np.isfinite(xy).all(axis=1).any():
            return True
    if any(len(c.get_paths()) or len(c.get_offsets()) for c in ax.collections):
        return True
    return any(np.isfinite(p.get_height()) and p.get_height() != 0 for p in ax.patches if hasattr(p, "get_height"))


def _covered_points(ax, box) -> int:
    """How many drawn line vertices of `ax` lie inside `box` (display coordinates)."""
    n = 0
    for line in ax.lines:
        xy = np.asarray(line.get_xydata(), dtype=float)
        xy = xy[np.isfinite(xy).all(axis=1)]
        if len(xy):
            pts = line.get_transform().transform(xy)
            n += int(((pts[:, 0] > box.x0) & (pts[:, 0] < box.x1) & (pts[:, 1] > box.y0) & (pts[:, 1] < box.y1)).sum())
    return n


def figure_problems(fig, drawn: bool = False) -> list[str]:
    """What makes `fig` unreadable: no title (a figure of several panels needs a suptitle), a panel with no data,
    a legend that repeats an entry or covers drawn points, an axis in offset or multiplier notation. [ours]
    `drawn`: the figure was just drawn at its own dpi (save_checked), so it is not drawn again."""
    if not drawn:
        fig.canvas.draw()  # tick labels, offsets and legend boxes exist only once drawn
    problems = []
    axes = [ax for ax in fig.axes if ax.get_visible()]
    sup = fig.get_suptitle().strip()
    if not sup and not (len(axes) == 1 and axes[0].get_title().strip()):
        problems.append("no title")
    if not axes:
        problems.append("no panel")
    for ax in axes:
        name = ax.get_title() or f"panel {fig.axes.index(ax) + 1}"
        if not _has_data(ax):
            problems.append(f"empty panel '{name}'")
        for axis, which in ((ax.xaxis, "x"), (ax.yaxis, "y")):
            if axis.get_offset_text().get_text().strip():
                problems.append(f"'{name}' {which} axis in offset notation ({axis.get_offset_text().get_text()})")
    legends = [(leg, None) for leg in fig.legends] + [(ax.get_legend(), ax) for ax in axes if ax.get_legend()]
    for leg, owner in legends:
        labels = [t.get_text() for t in leg.get_texts()]
        repeated = sorted({lab for lab in labels if labels.count(lab) > 1})
        if repeated:
            problems.append(f"legend repeats {repeated}")
        box = leg.get_window_extent()
        for ax in (axes if owner is None else [owner]):
            covered = _covered_points(ax, box)
            if covered:
                problems.append(f"legend covers {covered} drawn points of '{ax.get_title() or 'a panel'}'")
    return problems


def save_checked(fig, path: Path) -> Path:
    """Save `fig` at `path` (deterministic bytes) once it passes figure_problems; FigureProblem otherwise. The
    figure is drawn once: rendered at its own dpi into memory, checked on that drawing, then written."""
    fig.set_dpi(DPI)  # savefig then renders at the figure's dpi, and the check reads the same layout
    png = io.BytesIO()
    fig.savefig(png, format="png", dpi=DPI, metadata=SAVE_METADATA)
    problems = figure_problems(fig, drawn=True)
    plt.close(fig)
    if problems:
        raise FigureProblem(f"{path.name}: " + "; ".join(problems))
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(png.getvalue())
    return path


def _save(fig, out: Path, name: str) -> str:
    """save_checked at out/figures/name; returns the path relative to `out`."""
    save_checked(fig, out / FIG_DIR / name)
    return f"{FIG_DIR}/{name}"


def unreadable_note(e: FigureProblem) -> str:
    """The index's line for a figure that was not saved because figure_problems found something."""
    return f"figure {FIG_DIR}/{e} (not drawn: unreadable)"


def _emit(produced: Produced, skipped: list[str], fig, out: Path, name: str, desc: str, n: int) -> None:
    """Save one figure into `produced`, or list it in `skipped` with what makes it unreadable."""
    try:
        produced.append((_save(fig, out, name), desc, n))
    except FigureProblem as e:
        skipped.append(unreadable_note(e))


def _steps_text(runs: pd.DataFrame) -> str:
    """The budget in environment steps per run ('240k env steps per run', '24k-1.0M env steps per run')."""
    vals = [v for s in runs.get("total_steps", pd.Series(dtype=float)) for v in str(s).split(",") if v.strip()]
    steps = sorted({float(v) for v in vals if np.isfinite(float(v))})  # runs: numbers; cells: "240000,480000"
    if not steps:
        return "steps per run not recorded"
    span = _count(steps[0]) if len(steps) == 1 else f"{_count(steps[0])}-{_count(steps[-1])}"
    return f"{span} env steps per run"


def _count(x: float) -> str:
    return f"{x / 1e6:.1f}M" if x >= 1e6 else f"{x / 1e3:.0f}k" if x >= 1e4 else f"{x:.0f}"


def _figure_legend(fig, axes, ncol: int = 3, extra: list | None = None) -> None:
    """One legend below the panels, outside the data (the figure needs layout="constrained", which makes room for
    it): each label once, from the lines of `axes`, then the handles `extra`."""
    seen: dict[str, object] = {}
    for ax in np.ravel(axes):
        for h, lab in zip(*ax.get_legend_handles_labels()):
            seen.setdefault(lab, h)
    for h in extra or []:
        seen.setdefault(h.get_label(), h)
    if seen:
        fig.legend(list(seen.values()), list(seen.keys()), loc="outside lower center", ncol=min(ncol, len(seen)), frameon=False)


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
        c = run_curves.load_curve(results.root / r["run_dir"])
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
        fig, axes = plt.subplots(2, 2, figsize=(10, 6.5), sharex="col", squeeze=False, layout="constrained")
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
                hits = [run_curves.sigma_reached_1(r, c) for r, c in pairs]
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
        for ax in axes.flat:  # a panel pair of an env with no run is not drawn (no empty panel)
            if not ax.lines:
                ax.set_visible(False)
        _figure_legend(fig, axes[0])
        fig.suptitle(
            f"Curriculum: success rate and $\\sigma$ vs steps per $\\zeta$, and direct training\n"
            f"sweep {sweep}, budget {budget} ({_steps_text(g)}), reference {reference}; line = mean over seeds, "
            f"band = $\\pm$1 std; dot = mean step where $\\sigma$ reaches 1",
            fontsize=9,
        )
        name = f"curriculum_{_slug(sweep)}_{_slug(budget)}{rsuf}.png"
        _emit(produced, notes, fig, out, name, f"curriculum figure (sweep {sweep}, budget {budget}, reference {reference})", n_used)
    if not produced:
        found = ", ".join(f"{e} in {w}" for e, w in sorted(set(zip(cur["exp"], cur["sweep"]))))
        notes.append(f"curriculum figure skipped: it draws sweep {paper.CURRICULUM_SWEEP} (python run.py -m "
                     f"+sweep={paper.CURRICULUM_SWEEP}), folder {agg.sweep_folder(results.root, paper.CURRICULUM_SWEEP)}, "
                     "which has no runs with curves; the other following-reward "
                     f"curriculum runs found ({found}) are one run type per sweep, nothing to compare")
    return produced


def _paper_values() -> dict[tuple[str, str], float]:
    """(exp, env) -> the paper's test success (%) in Table I or II, where it has one."""
    vals: dict[tuple[str, str], float] = {}
    for spec in paper.ENV_TABLES:
        for key, v in paper.env_table(spec).items():
            if np.isfinite(v):
                vals.setdefault(key, float(v))
    return vals


def learning_curves(results: agg.Results, out: Path, notes: list[str]) -> Produced:
    """Per sweep, budget and reference: training success vs steps, one panel per env with a curve, one line per exp,
    the paper's number dotted where it has one."""
    ok = results.ok
    produced: Produced = []
    if ok.empty:
        notes.append("learning curves skipped: no successful runs")
        return produced
    paper_pct = _paper_values()
    for (sweep, budget, reference), g in ok.groupby(["sweep", "budget", "reference"], sort=True):
        rsuf = _ref_suffix(ok, sweep, budget, reference)
        exps = sorted(set(g["exp"]))
        data, tests = {}, {}
        max_step = 1.0
        for (exp, env), ge in g.groupby(["exp", "env"], sort=True):
            curves = [c for _, c in _curves_for(results, ge)]
            band = _mean_band(curves, "success_rate")
            if band is not None and len(band[0]) >= 2:  # a run that never trained (a baseline) logs no curve to draw
                data[(exp, env)] = (curves, band)
                max_step = max(max_step, max(float(c["step"].max()) for c in curves))
            tcs = [t for t in (run_curves.load_test_curve(results.root / r) for r in ge["run_dir"]) if t is not None]
            if tcs:  # eval.at_checkpoints: the deterministic test at every checkpoint, one marker per run and test
                tests[(exp, env)] = tcs
        name = f"curves_{_slug(sweep)}_{_slug(budget)}{rsuf}.png"
        if not data:
            notes.append(f"figure {FIG_DIR}/{name} (learning curves, sweep {sweep} in {agg.sweep_folder(results.root, sweep)}, "
                         f"budget {budget}, reference {reference}) not drawn: no run of {', '.join(exps)} logged a training "
                         "curve (baselines do not train)")
            continue
        envs = [e for e in paper.ENVS if any((x, e) in data for x in exps)]
        envs += sorted({e for _, e in data} - set(envs))
        scale, xlabel = _steps_scale(max_step)
        ncols = min(4, len(envs))
        nrows = math.ceil(len(envs) / ncols)
        _style()
        fig, axes = plt.subplots(nrows, ncols, figsize=(max(3.2 * ncols, 6.4), 2.8 * nrows + 1.4), squeeze=False,
                                 sharey=True, layout="constrained")
        cmap = plt.get_cmap("tab10")
        colors = {e: cmap(i % 10) for i, e in enumerate(exps)}
        n_used, drew_paper = 0, False
        for i, env in enumerate(envs):
            ax = axes[i // ncols, i % ncols]
            for exp in exps:
                if (exp, env) not in data:
                    continue
                curves, (x, m, s) = data[(exp, env)]
                n_used += len(curves)
                ax.plot(x / scale, m * 100, color=colors[exp], lw=1.4, label=exp)
                ax.fill_between(x / scale, (m - s) * 100, (m + s) * 100, color=colors[exp], alpha=0.15, lw=0)
                for tc in tests.get((exp, env), []):
                    ax.plot(tc["step"] / scale, tc["test_success_rate"] * 100, "o", ms=3.5, mfc="none",
                            color=colors[exp], alpha=0.9)
                if (exp, env) in paper_pct:
                    ax.axhline(paper_pct[(exp, env)], color=colors[exp], ls=":", lw=1.2)
                    drew_paper = True
            ax.set_title(env)
            ax.set_ylim(-3, 103)
            if i % ncols == 0:
                ax.set_ylabel("success rate (%)")
            if i // ncols == nrows - 1 or i + ncols >= len(envs):
                ax.set_xlabel(xlabel)
        for k in range(len(envs), nrows * ncols):
            axes[k // ncols, k % ncols].set_visible(False)
        extra = []
        if drew_paper:
            extra.append(plt.Line2D([], [], color="gray", ls=":", lw=1.2, label="dotted: the paper's test success (Table I/II)"))
        if tests:
            extra.append(plt.Line2D([], [], color="gray", ls="none", marker="o", mfc="none",
                                    label="circles: deterministic test at each checkpoint, one per run"))
        _figure_legend(fig, axes, ncol=4, extra=extra)
        fig.suptitle(f"Training success rate per env: sweep {sweep}, budget {budget} ({_steps_text(g)}), reference {reference}\n"
                     "line = mean over seeds, band = $\\pm$1 std", fontsize=9)
        _emit(produced, notes, fig, out, name, f"learning curves per env and method (sweep {sweep}, budget {budget}, "
              f"reference {reference})", n_used)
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
            fig, ax = plt.subplots(figsize=(9, 4.4), layout="constrained")
            m_arr, s_arr = np.array(ours_m, dtype=float), np.array(ours_s, dtype=float)
            ax.bar(x - 0.2, np.nan_to_num(m_arr), 0.4, label="ours (this suite), mean +/- std over seeds", color="tab:blue")
            has = np.isfinite(s_arr) & np.isfinite(m_arr)
            if has.any():
                ax.errorbar(x[has] - 0.2, m_arr[has], yerr=s_arr[has], fmt="none", ecolor="black", capsize=3)
            ax.bar(x + 0.2, pap, 0.4, label=f"ours (paper, {spec.title}, test at sigma = 1 after 200M steps)", color="tab:gray")
            for xi, lab in enumerate(labels):
                if np.isfinite(m_arr[xi]):  # the value is written, so a 0 % bar is seen as 0, not as a missing run
                    top = m_arr[xi] + (np.nan_to_num(s_arr[xi]) if has[xi] else 0.0)
                    n_txt = f"\nn={by_env[lab].n}" if lab in by_env else ""
                    ax.annotate(f"{m_arr[xi]:.0f} %{n_txt}", (xi - 0.2, min(top, 96) + 1.5), ha="center", va="bottom",
                                fontsize=7, color="tab:blue")
                elif lab != "avg":
                    ax.annotate("no runs", (xi - 0.2, 1.5), ha="center", va="bottom", fontsize=7, rotation=90)
            ax.set_xticks(x)
            ax.set_xticklabels([lab.replace("_pose", "\npose ") for lab in labels])
            ax.set_ylabel("test success rate (%)")
            ax.set_ylim(0, 110)
            _figure_legend(fig, [ax], ncol=2)
            fig.suptitle(f"{spec.title}: ours vs paper per env\nsweep {spec.sweep}, budget {budget} ({_steps_text(g)}), "
                         f"reference {reference}; avg = mean of env means", fontsize=9)
            name = f"bars_ours_vs_paper_{spec.key}_{_slug(budget)}{rsuf}.png"
            _emit(produced, notes, fig, out, name, f"ours vs paper per env, {spec.title} (budget {budget}, reference {reference})",
                  int(g["n"].sum()))
    return produced


FOLLOWING_EXPS = ("ours", "ablation_full", "ours_fixed", "direct")  # the paper's reward, by preset (older runs
MAPPING_EXPS = ("vividex", "vividex_curriculum")                    # have no reward.kind in their config)


def _reward_kind(r: pd.Series) -> str | None:
    """'following' / 'mapping' for a PPO run with the paper's or ViViDex's reward alone (no edit, no residual)."""
    kind = r.get("reward_kind")
    if r["exp"] in FOLLOWING_EXPS or r["exp"] in MAPPING_EXPS:
        return "following" if r["exp"] in FOLLOWING_EXPS else "mapping"
    return kind if kind == "mapping" else None


def following_vs_mapping(results: agg.Results, out: Path, notes: list[str]) -> Produced:
    """Fingertip distance to the demo's pre-grasp frame and object height over episode steps: trajectory following
    beside trajectory mapping, one figure per env and (sweep, budget, reference) that holds both."""
    ok = results.ok
    traces = []
    for _, r in ok.iterrows():
        kind = _reward_kind(r)
        t = run_curves.load_trace(results.root / r["run_dir"]) if kind else None
        if t is not None:
            traces.append((r, t))
    if not traces:
        read = ", ".join(agg.sweep_folder(results.root, w) for w in sorted(set(ok["sweep"]))) or "no sweep folder"
        notes.append("figures/following_vs_mapping_* not drawn: no run of the following or the mapping reward has an "
                     f"episode_trace.csv in the sweeps read ({read})")
        return []
    groups: dict[tuple[str, str, str, str], list[tuple[pd.Series, pd.DataFrame]]] = {}
    for r, t in traces:
        groups.setdefault((r["env"], r["sweep"], r["budget"], r["reference"]), []).append((r, t))
    produced: Produced = []
    drawn_envs = set()
    for (env, sweep, budget, reference), pairs in sorted(groups.items(), key=lambda kv: (kv[0][0] != "sugar_pose2", kv[0])):
        kinds = {_reward_kind(r) for r, _ in pairs}
        if kinds != {"following", "mapping"}:
            continue
        by_exp: dict[str, list[pd.DataFrame]] = {}
        kind_of: dict[str, str | None] = {}
        for r, t in pairs:
            by_exp.setdefault(r["exp"], []).append(t)
            kind_of[r["exp"]] = _reward_kind(r)
        exps = sorted(by_exp, key=lambda e: (kind_of[e] != "following", e))
        _style()
        fig, (ax_d, ax_h) = plt.subplots(1, 2, figsize=(10, 4.2), layout="constrained")
        cmap = plt.get_cmap("tab10")
        for i, exp in enumerate(exps):
            label = f"{REWARD_LABELS.get(exp, exp)} (n={len(by_exp[exp])})"
            for ax, col in ((ax_d, "fingertip_dist_pregrasp"), (ax_h, "obj_height")):
                mb = _mean_band(by_exp[exp], col)
                if mb is None:
                    continue
                x, m, s = mb
                ax.plot(x, m, color=cmap(i % 10), lw=1.6, label=label)
                ax.fill_between(x, m - s, m + s, color=cmap(i % 10), alpha=0.15, lw=0)
        ax_h.axhline(SUCCESS_LIFT_M, color="gray", ls="--", lw=1.0, label=f"success: lifted {SUCCESS_LIFT_M:.2f} m (paper)")
        lo, hi = ax_h.get_ylim()
        ax_h.set_ylim(min(lo, -0.02), max(hi, SUCCESS_LIFT_M + 0.05))  # a still object reads as 0 m, not as noise
        ax_d.set_ylabel("sum of fingertip distances\nto pre-grasp frame (m)")
        ax_h.set_ylabel("object lift above its start (m)")
        for ax in (ax_d, ax_h):
            ax.set_xlabel("episode step")
        _figure_legend(fig, [ax_d, ax_h], ncol=2)
        g = pd.DataFrame([r for r, _ in pairs])
        fig.suptitle(f"Trajectory following vs mapping on {env}: the test episode of each run, mean over seeds, band = "
                     f"+/- 1 std\nsweep {sweep}, budget {budget} ({_steps_text(g)}), reference {reference}", fontsize=9)
        rsuf = "" if env not in drawn_envs else f"_{_slug(sweep)}_{_slug(budget)}_{_slug(str(reference))}"
        name = f"following_vs_mapping_{_slug(env)}{rsuf}.png"
        drawn_envs.add(env)
        _emit(produced, notes, fig, out, name, f"trajectory following vs mapping, {env} (sweep {sweep}, budget {budget}, "
              f"reference {reference})", len(pairs))
    lone = sorted({env for (env, *_), pairs in groups.items()} - drawn_envs)
    if lone:
        notes.append(f"figures/following_vs_mapping_<env>.png not drawn for {', '.join(lone)}: no sweep, budget and reference "
                     "holds runs of both rewards there (a figure compares like with like)")
    return produced


def all_figures(results: agg.Results, cells: pd.DataFrame, out: Path, skipped: list[str]) -> Produced:
    """Every figure of this module; `skipped` gets one line per figure not drawn, with the reason."""
    produced: Produced = []
    produced += curriculum_figure(results, out, skipped)
    produced += learning_curves(results, out, skipped)
    produced += bars_ours_vs_paper(cells, out, skipped, results.root)
    produced += following_vs_mapping(results, out, skipped)
    return produced
