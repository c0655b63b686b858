"""The edit policy's table and figure: the edit policy per env at sigma = 1, beside what it is measured against.

Per env: the edit policy's seeds (steps, first training success, first step whose held-out test reached 80 %,
final test at sigma = 1 and at 1.5x the range), the zero and the random edit on the same test poses, the CEM edit
search (object-centric), the paper's `ours` at this machine's CPU budgets, and the paper's `ours` (Table I,
200M steps). Then the mean over envs and the acceptance check: every one of the 8 envs with >= 3 seeds, each
run <= 2M steps, mean test >= the paper's Table I average of `ours`.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd

from adadex.analysis import aggregate as agg
from adadex.analysis import claims, paper, run_curves
from adadex.analysis.beyond import _first_step, _k, _save

EXP = "edit_policy_yaw"  # the variant the acceptance is checked on (a config knob of the CLI: --exp)
SWEEP = "beyond"
CEM_EXP = "demo_edit_oc"
OURS_EXPS = ("ours", "ours_fixed")
# the closed-loop variants: on top of EXP (the 8 envs), and on top of a Table IV skill's edit policy (the lying bottle)
RESIDUAL_EXPS = ("edit_policy_yaw_residual", "edit_policy_skill_residual")
ACCEPT_SEEDS = 3  # the goal set for the edit policy: 3 seeds per env
ACCEPT_MAX_STEPS = 2_000_000  # and <= 1/100 of the paper's 200M steps per env


def _metrics(results: agg.Results, row) -> dict:
    return json.loads((results.root / row.run_dir / "metrics.json").read_text())


def _pct(values, nd: int = 0) -> str:
    """Mean (`nd` decimals) +- sample sd over seeds of rates, in %; "-" when none is measured."""
    v = [float(x) for x in values if x is not None and not math.isnan(float(x))]
    if not v:
        return "-"
    sd = f" +- {100 * np.std(v, ddof=1):.0f}" if len(v) > 1 else ""
    return f"{100 * np.mean(v):.{nd}f}{sd} %"


def policy_runs(results: agg.Results, exp: str = EXP, sweep: str = SWEEP) -> pd.DataFrame:
    """One row per (env, seed) of `exp` (one results folder per seed): steps, first success, steps to 80 % held-out,
    test, 1.5x test, commit."""
    ok = results.ok
    rows = []
    for r in ok[(ok["sweep"] == sweep) & (ok["exp"] == exp)].itertuples():
        m = _metrics(results, r)
        rows.append({"env": r.env, "seed": int(r.seed), "total_steps": float(m["total_steps"]),
                     "first_success_step": m.get("first_success_step"), "steps_to_test_80": m.get("steps_to_test_80"),
                     "test": float(m["test_success_rate"]), "test_wide": m.get("test_wide_success_rate"),
                     "test_episodes_outcomes": m.get("test_success_episodes"),
                     "git_commit": r.git_commit, "dirty": bool(r.dirty), "run_dir": r.run_dir})
    df = pd.DataFrame(rows)
    if df.empty:
        return df
    return df.sort_values(["env", "seed"], kind="mergesort").reset_index(drop=True)


# the sweeps whose baselines this table shows: its own runs' poses and protocol (the real-conditions sweep's baselines,
# on other poses under another protocol, belong to its own table, adadex.analysis.real_conditions)
BASELINE_SWEEPS = (SWEEP, "beyond_residual_baselines")


def _baseline(results: agg.Results, kind: str, env: str, exp: str, seed: int | None = None) -> list[float]:
    """Test successes of the `kind` baselines made for `exp` on `env` in BASELINE_SWEEPS (one seed, or all)."""
    ok = results.ok
    sel = ok[(ok["exp"] == f"baseline_{kind}") & (ok["env"] == env) & ok["sweep"].isin(BASELINE_SWEEPS)]
    if seed is not None:
        sel = sel[sel["seed"] == seed]
    out = []
    for r in sel.itertuples():
        m = _metrics(results, r)
        if m.get("baseline_of") == exp:
            out.append(float(m["test_success_rate"]))
    return out


def _ours_cpu(results: agg.Results, env: str) -> str:
    """The paper's method on this machine: best test over every `ours` / `ours_fixed` run of the env, the most
    steps any of them ran, and whether any training episode succeeded."""
    ok = results.ok
    sel = ok[ok["exp"].isin(OURS_EXPS) & (ok["env"] == env)]
    if sel.empty:
        return "not run"
    tests, steps, first = [], [], []
    for r in sel.itertuples():
        m = _metrics(results, r)
        tests.append(float(m["test_success_rate"]))
        steps.append(float(m["total_steps"]))
        step = _first_step(run_curves.load_curve(results.root / r.run_dir), "success_rate", 0.0, strict=True)
        if not math.isnan(step):
            first.append(step)
    fs = f", first success {_k(min(first))}" if first else ", no success"
    return f"{100 * max(tests):.0f} % ({len(sel)} run{'s' if len(sel) > 1 else ''}, <= {_k(max(steps))}{fs})"


def _cem(results: agg.Results, env: str) -> str:
    ok = results.ok
    sel = ok[(ok["sweep"] == SWEEP) & (ok["exp"] == CEM_EXP) & (ok["env"] == env)]
    if sel.empty:
        return "-"
    tests = [float(_metrics(results, r)["test_success_rate"]) for r in sel.itertuples()]
    refs = sorted({str(x) for x in sel["reference"]})
    return f"{_pct(tests)} ({len(tests)} seed{'s' if len(tests) > 1 else ''}, ref {', '.join(refs)})"


def env_mean_ci(per_env: list[np.ndarray], draws: int = claims.BOOTSTRAP, seed: int = claims.RNG_SEED) -> tuple[float, float]:
    """Percentile interval (claims.CI) of the mean over envs of each env's mean over seeds, resampling the seeds
    within each env (a stratified bootstrap: every draw keeps every env). It shows how far the seeds spread the
    mean; it does not include the binomial noise of each seed's 20 test poses."""
    per_env = [np.asarray(v, dtype=float) for v in per_env if len(v)]
    if not per_env:
        return math.nan, math.nan
    rng = np.random.default_rng(seed)
    total = np.zeros(draws)
    for v in per_env:
        total += v[rng.integers(0, len(v), size=(draws, len(v)))].mean(axis=1)
    return claims._quantiles(total / len(per_env))


def env_mean_ci_poses(per_env: list[list[np.ndarray]], draws: int = claims.BOOTSTRAP,
                      seed: int = claims.RNG_SEED) -> tuple[float, float]:
    """As env_mean_ci, with each seed's test poses resampled too: per env the seeds are drawn with
    replacement, then each drawn seed's episode outcomes (0 / 1 arrays) with replacement, so the interval holds the
    binomial noise of the test poses beside the spread of the seeds; every draw keeps every env."""
    per_env = [[np.asarray(o, dtype=float) for o in seeds if len(o)] for seeds in per_env]
    per_env = [seeds for seeds in per_env if seeds]
    if not per_env:
        return math.nan, math.nan
    rng = np.random.default_rng(seed)
    total = np.zeros(draws)
    for seeds in per_env:
        pick = rng.integers(0, len(seeds), size=(draws, len(seeds)))
        env_sum = np.zeros(draws)
        for j in range(len(seeds)):
            for k, o in enumerate(seeds):  # the draws whose j-th seed is seed k resample k's poses
                rows = np.nonzero(pick[:, j] == k)[0]
                if rows.size:
                    env_sum[rows] += o[rng.integers(0, len(o), size=(rows.size, len(o)))].mean(axis=1)
        total += env_sum / len(seeds)
    return claims._quantiles(total / len(per_env))


def acceptance(runs: pd.DataFrame, paper_avg: float, envs=paper.ENVS) -> dict:
    """The goal's check: every env with >= ACCEPT_SEEDS seeds, each run <= ACCEPT_MAX_STEPS, mean over the 8 envs'
    means >= the paper's average. Reports what is missing rather than a partial mean as the verdict."""
    per_env = {e: runs[runs["env"] == e] for e in envs}
    seeds = {e: len(g) for e, g in per_env.items()}
    over = sorted({e for e, g in per_env.items() if (g["total_steps"] > ACCEPT_MAX_STEPS).any()})
    present = [e for e in envs if seeds[e] > 0]
    mean_present = float(np.mean([per_env[e]["test"].mean() for e in present])) if present else math.nan
    outcomes = runs["test_episodes_outcomes"] if "test_episodes_outcomes" in runs.columns else pd.Series(dtype=object)
    with_poses = bool(len(outcomes)) and all(isinstance(o, (list, tuple)) and len(o) for o in outcomes)
    if with_poses:  # every run kept its episodes: resample the poses too
        lo, hi = env_mean_ci_poses([list(per_env[e]["test_episodes_outcomes"]) for e in present])
    else:
        lo, hi = env_mean_ci([per_env[e]["test"].to_numpy() for e in present])
    complete = all(seeds[e] >= ACCEPT_SEEDS for e in envs) and not over
    verdict = ("met" if mean_present * 100 >= paper_avg else "not met") if complete else "incomplete"
    return {"verdict": verdict, "mean_pct": 100 * mean_present, "envs_run": len(present), "paper_avg": paper_avg,
            "seeds": seeds, "over_budget": over, "ci_pct": (100 * lo, 100 * hi),
            "ci_over": "seeds within each env and poses within each seed" if with_poses else "seeds within each env"}


def residual_md(results: agg.Results, exps: tuple[str, ...] = RESIDUAL_EXPS, sweep: str = SWEEP) -> str:
    """The closed-loop check: per run of each of `exps` (residual PPO on top of an edit policy's edit), its test
    beside the zero residual (the edit policy's open-loop edit) and a random residual on the same test poses (the
    PPO protocol's, which are not the edit policy's own test poses). "" when there are none."""
    ok = results.ok
    sel = ok[(ok["sweep"] == sweep) & ok["exp"].isin(exps)].copy()
    if sel.empty:
        return ""
    sel["order"] = sel["exp"].map({e: i for i, e in enumerate(exps)})
    sel = sel.sort_values(["order", "env", "seed"], kind="mergesort")
    present = set(sel["exp"])
    lines = ["**Closed loop: " + ", ".join(f"`{e}`" for e in exps if e in present) + "** (PPO on small "
             "residual actions around an edit policy's edited reference, success reward; steps = the edit policy's "
             "training + the residual's). Test at sigma = 1 on the PPO test protocol's 20 poses, beside a zero residual "
             "(= the edit policy's open-loop edit) and a uniform random residual on the same poses.", "",
             "| env | seed | variant | steps | residual PPO | zero residual (edit policy alone) | random residual |",
             "|---|---|---|---|---|---|---|"]
    for r in sel.itertuples():
        m = _metrics(results, r)
        steps = float(m["total_steps"]) + float(m.get("pretrain_steps") or 0)
        base = {kind: _pct(_baseline(results, kind, r.env, r.exp, seed=r.seed)) for kind in ("zero", "random")}
        lines.append(f"| {r.env} | {int(r.seed)} | `{r.exp}` | {_k(steps)} | **{_pct([m['test_success_rate']])}** | "
                     f"{base['zero']} | {base['random']} |")
    return "\n".join(lines) + "\n"


def table_md(results: agg.Results, exp: str = EXP, paper_dir: Path | None = None) -> str:
    """Markdown: one row per env, the mean row, the acceptance line, and the closed-loop check."""
    runs = policy_runs(results, exp)
    t1 = paper.env_table(paper.TABLE1, paper_dir)
    paper_avg = t1.get(("ours", "avg"), float(np.mean([t1[("ours", e)] for e in paper.ENVS])))
    head = ["env", "seeds", "steps (max)", "first success (median)", "80 % held-out from (per seed)",
            "test at sigma = 1", "at 1.5x the range", "zero / random edit", "CEM search (object-centric)",
            "`ours` on this CPU", "paper's `ours` (200M)"]
    lines = [f"**Beyond the paper: the edit policy `{exp}` at sigma = 1** (sweep `{SWEEP}`, results/{SWEEP}/{exp}/; the "
             "project's 2-core CPU VM). steps = every simulated control step of training (the periodic held-out tests "
             "only watch and are not counted); first success = the training step of the first lifted episode; 80 % "
             "held-out = the first training step at which the deterministic policy lifted >= 8 of the 10 held-out "
             "poses; test = the final test on 20 poses never trained on, mean +- sd over seeds; zero / random edit = "
             "the shipped grasp moved with the object, and a uniform edit in the policy's box, on the same poses; "
             "`ours` on this CPU = the best test of every run of the paper's method in the results read (fixed pose "
             "or curriculum; `make tables` reads the table sweeps only, not the learning checks under "
             "results/diagnosis/) and the most steps any ran.", "", "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    means = {"test": [], "wide": [], "zero": [], "random": [], "paper": []}
    for env in paper.ENVS:
        g = runs[runs["env"] == env] if not runs.empty else runs
        zero, rand = _baseline(results, "zero", env, exp), _baseline(results, "random", env, exp)
        p = t1.get(("ours", env))
        if len(g):
            means["test"].append(g["test"].mean())
            wide = [w for w in g["test_wide"] if w is not None]
            means["wide"].append(np.mean(wide) if wide else math.nan)
            means["zero"].append(np.mean(zero) if zero else math.nan)
            means["random"].append(np.mean(rand) if rand else math.nan)
            means["paper"].append(p if p is not None else math.nan)
        s80 = ", ".join(_k(x) for x in g["steps_to_test_80"]) if len(g) else "-"
        first = [float(x) for x in g["first_success_step"] if x is not None] if len(g) else []
        lines.append("| " + " | ".join([
            env, str(len(g)), _k(g["total_steps"].max()) if len(g) else "-",
            _k(float(np.median(first))) if first else "-", s80,
            f"**{_pct(g['test'])}**" if len(g) else "not run", _pct(g["test_wide"]) if len(g) else "-",
            f"{_pct(zero)} / {_pct(rand)}", _cem(results, env), _ours_cpu(results, env),
            f"{p:.2f} %" if p is not None else "-",
        ]) + " |")

    def m(key, pct=True):
        v = [x for x in means[key] if not math.isnan(x)]
        return "-" if not v else (f"{100 * np.mean(v):.1f} %" if pct else f"{np.mean(v):.2f} %")

    n = len(means["test"])
    lines.append("| " + " | ".join([f"**mean over the {n} envs run**", "", "", "", "", f"**{m('test')}**", m("wide"),
                                    f"{m('zero')} / {m('random')}", "", "", m("paper", pct=False)]) + " |")
    acc = acceptance(runs, paper_avg) if not runs.empty else None
    if acc is None:
        lines += ["", f"_No `{exp}` runs yet in sweep `{SWEEP}` ({agg.sweep_folder(results.root, SWEEP)}{exp}/; "
                  "`python run.py -m +sweep=edit_policy_yaw`)._"]
    else:
        short = [f"{e} ({s})" for e, s in acc["seeds"].items() if s < ACCEPT_SEEDS]
        lines += ["", f"**Acceptance (the edit policy's goal): {acc['verdict']}.** Mean test over the {acc['envs_run']} envs run: "
                  f"{acc['mean_pct']:.1f} % ({int(claims.CI * 100)} % bootstrap over {acc['ci_over']}: "
                  f"{acc['ci_pct'][0]:.1f}-{acc['ci_pct'][1]:.1f} %), against the paper's Table I average of `ours`, {acc['paper_avg']:.2f} % "
                  f"(8 envs, 200M steps each). Needs all 8 envs with >= {ACCEPT_SEEDS} seeds, each <= "
                  f"{ACCEPT_MAX_STEPS / 1e6:.0f}M steps" + (f"; short of seeds: {', '.join(short)}" if short else "")
                  + (f"; over the step limit: {', '.join(acc['over_budget'])}" if acc["over_budget"] else "") + "."]
        lines += ["", "Commits: " + ", ".join(sorted({str(c)[:10] + ("-dirty" if d else "") for c, d in
                                                     zip(runs["git_commit"], runs["dirty"])})) + "."]
    closed = residual_md(results)
    return "\n".join(lines) + "\n" + ("\n" + closed if closed else "")


def figure(results: agg.Results, out: Path, exp: str = EXP, name: str = "edit_policy_curves.png",
           paper_dir: Path | None = None) -> Path | None:
    """Per env: the edit policy's training success (mean over seeds, band = min..max) and held-out test, the CEM
    search's held-out test, `ours` on this CPU, and as levels the paper's `ours`, the zero and the random edit."""
    from adadex.analysis.figures import _figure_legend, _steps_text, plt

    runs = policy_runs(results, exp)
    if runs.empty:
        return None
    t1 = paper.env_table(paper.TABLE1, paper_dir)
    ok = results.ok
    fig, axes = plt.subplots(2, 4, figsize=(18, 8.0), squeeze=False, sharey=True, layout="constrained")
    for ax, env in zip(axes.flat, paper.ENVS):
        g = runs[runs["env"] == env]
        curves = [(r, run_curves.load_curve(results.root / r.run_dir)) for r in g.itertuples()]
        curves = [(r, c) for r, c in curves if c is not None and len(c)]
        ys, tests = [], []
        grid = np.geomspace(max(1.0, min(c["step"].iloc[0] for _, c in curves)), g["total_steps"].max(), 120) if curves else None
        for _, c in curves:
            y = pd.to_numeric(c["success_rate"], errors="coerce").rolling(5, min_periods=1).mean()
            ys.append(np.interp(grid, c["step"], y, left=np.nan, right=np.nan))
            if "test_success_rate" in c.columns:
                t = c[["step", "test_success_rate"]].dropna()
                tests.append((t["step"], t["test_success_rate"]))
        if ys:
            a = np.vstack(ys)
            ax.plot(grid / 1e3, np.nanmean(a, 0), color="C0", lw=1.6, label=f"{exp}: training success (mean over seeds)")
            ax.fill_between(grid / 1e3, np.nanmin(a, 0), np.nanmax(a, 0), color="C0", alpha=0.18, lw=0)
        for i, (x, y) in enumerate(tests):
            ax.plot(x / 1e3, y, color="C0", lw=0.8, ls="--", alpha=0.7, label=f"{exp}: held-out test (per seed)" if i == 0 else None)
        if len(g):
            ax.scatter(g["total_steps"] / 1e3, g["test"], color="C0", marker="*", s=70, zorder=5,
                       label=f"{exp}: final test, 20 new poses (per seed)")
        cem = ok[(ok["sweep"] == SWEEP) & (ok["exp"] == CEM_EXP) & (ok["env"] == env)]
        for i, r in enumerate(cem.itertuples()):
            c = run_curves.load_curve(results.root / r.run_dir)
            if c is not None and "test_success_rate" in c.columns:
                t = c[["step", "test_success_rate"]].dropna()
                ax.plot(t["step"] / 1e3, t["test_success_rate"], color="C1", lw=1.0,
                        label="CEM edit search (object-centric): held-out test" if i == 0 else None)
        ours = ok[ok["exp"].isin(OURS_EXPS) & (ok["env"] == env)]
        for i, r in enumerate(ours.itertuples()):
            c = run_curves.load_curve(results.root / r.run_dir)
            if c is not None and "success_rate" in c.columns:
                y = pd.to_numeric(c["success_rate"], errors="coerce").rolling(10, min_periods=1).mean()
                ax.plot(c["step"] / 1e3, y, color="C3", lw=0.8, alpha=0.7,
                        label="paper's ours on this CPU: training success (every run)" if i == 0 else None)
        p = t1.get(("ours", env))
        if p is not None:
            ax.axhline(p / 100, color="k", ls=":", lw=1.0, label="paper's ours, test at sigma 1 after 200M steps")
        for kind, ls, col in (("zero", "-.", "C2"), ("random", "-.", "C7")):
            b = _baseline(results, kind, env, exp)
            if b:
                ax.axhline(np.mean(b), color=col, ls=ls, lw=1.0, label=f"{kind} edit: test on the same poses")
        ax.set_title(env + ("" if len(g) else " (edit policy not run)"))
        ax.set_xscale("log")  # the edit policy learns within thousands of steps; ours ran up to 1M
        ax.set_xlim(1, 1.3e3)
        ax.set_xlabel("environment steps (thousands; every simulated control step)")
        ax.set_ylim(-0.03, 1.03)
        ax.grid(alpha=0.3)
    for ax in axes[:, 0]:
        ax.set_ylabel("success rate")
    _figure_legend(fig, axes, ncol=3)
    fig.suptitle(f"Beyond the paper: the edit policy `{exp}` at sigma = 1 ({_steps_text(runs)}) beside the CEM search, the "
                 "paper's method on this CPU and the paper's number", fontsize=11)
    return _save(fig, out, name)


def main(argv: list[str] | None = None) -> int:
    import argparse

    ap = argparse.ArgumentParser(prog="python -m adadex.analysis.edit_policy_table", description=__doc__.split("\n\n")[0])
    ap.add_argument("--results", default="results")
    ap.add_argument("--out", default="paper_tables/generated", help="folder for edit_policy.md and figures/")
    ap.add_argument("--exp", default=EXP, help="the edit-policy variant to report (default: %(default)s)")
    a = ap.parse_args(argv)
    results = agg.load_results(a.results)
    md = table_md(results, a.exp)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "edit_policy.md").write_text(md, encoding="utf-8")
    print(md)
    fig = figure(results, out / "figures", a.exp)
    if fig is not None:
        print(f"figure: {fig}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
