"""The paper's claims, checked from committed results: `make tables` writes claims.md and claims.csv.

Each claim is one line per (budget, robot reference) group of runs that can test it, computed from the runs'
metrics.json / curve.csv / selection.json; never typed. Columns: `claim`, `paper_evidence` (from the paper's
numbers in paper_tables/paper, or the figure it rests on), `suite_value`, `n_seeds`, `budget`, `verdict`,
`test`.

Verdicts (project's rule; the paper states no test):
- `holds`: the 95 % bootstrap interval of the effect lies on the claimed side of 0 (for an ordering: the
  suite's order of the means is the paper's order);
- `does_not_hold`: there is signal (some run succeeds) but the interval reaches 0 or the other side;
- `not_testable`: no runs, fewer than MIN_PAIRS paired values, or every compared run at 0 % (a budget that
  separates nothing cannot test a difference).

Tests: paired differences over (env, seed) with a percentile bootstrap of their mean (BOOTSTRAP draws,
fixed generator seed, so the output is deterministic); Spearman's rank correlation with a bootstrap over
runs for the zeta claims; a bootstrap over trials within each task for selection vs random.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy.stats import rankdata

from adadex.analysis import aggregate as agg
from adadex.analysis import paper, run_curves

BOOTSTRAP = 10_000  # resamples per interval
CI = 0.95
MIN_PAIRS = 3  # fewer paired values than this: not testable (the floor is 3 seeds)
RNG_SEED = 0
HOLDS, DOES_NOT_HOLD, NOT_TESTABLE = "holds", "does_not_hold", "not_testable"
COLUMNS = ["claim", "paper_evidence", "suite_value", "n_seeds", "budget", "verdict", "test"]


@dataclass(frozen=True)
class Line:
    claim: str
    paper_evidence: str
    suite_value: str
    n_seeds: int
    budget: str
    verdict: str
    test: str

    def row(self) -> list:
        return [self.claim, self.paper_evidence, self.suite_value, self.n_seeds, self.budget, self.verdict, self.test]


# ------------------------------------------------------------------------------------------- statistics


def _resamples(n: int, draws: int, seed: int) -> np.ndarray:
    return np.random.default_rng(seed).integers(0, n, size=(draws, n))


def _quantiles(stats: np.ndarray) -> tuple[float, float]:
    stats = stats[np.isfinite(stats)]
    if stats.size == 0:
        return math.nan, math.nan
    a = (1.0 - CI) / 2.0
    return float(np.quantile(stats, a)), float(np.quantile(stats, 1.0 - a))


def bootstrap_ci(values: np.ndarray, draws: int = BOOTSTRAP, seed: int = RNG_SEED) -> tuple[float, float]:
    """Percentile interval (CI) of the mean of `values` over resamples with replacement."""
    values = np.asarray(values, dtype=float)
    return _quantiles(values[_resamples(len(values), draws, seed)].mean(axis=1))


def stratified_ci(outcomes: dict[str, list[np.ndarray]], draws: int = BOOTSTRAP, seed: int = RNG_SEED) -> tuple[float, float]:
    """Percentile interval of the mean over strata (envs) of each stratum's mean over its seeds of the mean of that
    seed's per-episode outcomes: each resample draws the seeds of every env with replacement and, within each drawn
    seed, its episodes with replacement (the two sources of spread a rate over a few seeds of a few poses has)."""
    g = np.random.default_rng(seed)
    env_means = []
    for runs in outcomes.values():
        runs = [np.asarray(r, dtype=float) for r in runs if len(r)]
        if not runs:
            continue
        pick = g.integers(0, len(runs), size=(draws, len(runs)))
        total = np.zeros(draws)
        for k in range(len(runs)):  # each drawn seed gets episodes of its own resample
            fresh = np.stack([r[g.integers(0, len(r), size=(draws, len(r)))].mean(axis=1) for r in runs])
            total += fresh[pick[:, k], np.arange(draws)]
        env_means.append(total / len(runs))
    if not env_means:
        return math.nan, math.nan
    return _quantiles(np.mean(env_means, axis=0))


def spearman(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Spearman's rho along the last axis (average ranks for ties, inf ranks last); NaN where one side is constant."""
    rx, ry = rankdata(x, axis=-1), rankdata(y, axis=-1)
    rx, ry = rx - rx.mean(axis=-1, keepdims=True), ry - ry.mean(axis=-1, keepdims=True)
    den = np.sqrt((rx * rx).sum(axis=-1) * (ry * ry).sum(axis=-1))
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(den > 0, (rx * ry).sum(axis=-1) / np.where(den > 0, den, 1.0), np.nan)


def spearman_ci(x: np.ndarray, y: np.ndarray, draws: int = BOOTSTRAP, seed: int = RNG_SEED) -> tuple[float, float]:
    """Percentile interval of Spearman's rho over resamples of the (x, y) pairs."""
    idx = _resamples(len(x), draws, seed)
    return _quantiles(spearman(np.asarray(x, dtype=float)[idx], np.asarray(y, dtype=float)[idx]))


def _pm(v: np.ndarray) -> str:
    sd = f"{np.std(v, ddof=1):.1f}" if len(v) > 1 else "–"
    return f"{np.mean(v):.1f} ± {sd}"


def _signed(x: float) -> str:
    return f"{x:+.1f}" if np.isfinite(x) else "nan"


# ------------------------------------------------------------------------------------------------ data


def _ok(results: agg.Results) -> pd.DataFrame:
    r = results.runs if not results.runs.empty else pd.DataFrame(columns=agg.RUN_COLUMNS)
    return r[r["status"] == "ok"]


def _groups(df: pd.DataFrame):
    """(budget, reference, rows) per group; runs of different budgets or references are never compared."""
    if df.empty:
        return []
    return [(str(b), str(ref), g) for (b, ref), g in df.groupby(["budget", "reference"], sort=True)]


def _paired(a: pd.DataFrame, b: pd.DataFrame) -> pd.DataFrame:
    """Rows (env, seed, a, b): test success in percent of the two arms, matched on (env, seed)."""
    ka = a.groupby(["env", "seed"])["test_success_rate"].mean().rename("a")
    kb = b.groupby(["env", "seed"])["test_success_rate"].mean().rename("b")
    p = pd.concat([ka, kb], axis=1, join="inner").reset_index()
    p[["a", "b"]] *= 100.0
    return p.sort_values(["env", "seed"]).reset_index(drop=True)


def _paper_avg(spec: paper.TableSpec, exp: str, paper_dir) -> float | None:
    return paper.env_table(spec, paper_dir).get((exp, "avg"))


def _fmt_paper(v: float | None) -> str:
    return "–" if v is None else f"{v:.2f} %"


# --------------------------------------------------------------------------------------------- claims


def paired_claim(ok: pd.DataFrame, claim: str, evidence: str, sweep: str, better: tuple[str, str],
                 worse: tuple[str, str], select: Callable[[pd.DataFrame, str], pd.DataFrame] | None = None) -> list[Line]:
    """`better` beats `worse` ((key, label) arms in `sweep`): paired over (env, seed), bootstrap of the mean
    difference. `select(rows, key)` picks an arm's runs (default: rows whose exp is `key`)."""
    pick = select or (lambda rows, key: rows[rows["exp"] == key])
    rows = ok[ok["sweep"] == sweep]
    test = (f"paired over (env, seed) in sweep `{sweep}`: mean of {better[1]} − {worse[1]} (percentage points), "
            f"{int(CI * 100)} % percentile bootstrap over pairs ({BOOTSTRAP} draws); holds if the interval is above 0")
    lines = []
    for budget, ref, g in _groups(rows):
        p = _paired(pick(g, better[0]), pick(g, worse[0]))
        if p.empty:
            continue
        d = (p["a"] - p["b"]).to_numpy()
        n_seeds = int(p["seed"].nunique())
        value = (f"{better[1]} {_pm(p['a'].to_numpy())} vs {worse[1]} {_pm(p['b'].to_numpy())} % "
                 f"({len(p)} pair(s), {p['env'].nunique()} env(s), ref {ref})")
        if len(p) < MIN_PAIRS:
            verdict, value = NOT_TESTABLE, value + f"; fewer than {MIN_PAIRS} pairs"
        elif not (p[["a", "b"]].to_numpy() > 0).any():
            verdict, value = NOT_TESTABLE, value + "; every run at 0 %: this budget separates nothing"
        else:
            lo, hi = bootstrap_ci(d)
            value += f"; difference {_signed(float(d.mean()))} [{_signed(lo)}, {_signed(hi)}]"
            verdict = HOLDS if lo > 0 else DOES_NOT_HOLD
        lines.append(Line(claim, evidence, value, n_seeds, budget, verdict, test))
    if not lines:
        lines.append(Line(claim, evidence, f"no paired runs of {better[1]} and {worse[1]} in sweep `{sweep}`", 0, "–",
                          NOT_TESTABLE, test))
    return lines


def following_beats_mapping(ok: pd.DataFrame, paper_dir=None) -> list[Line]:
    t = paper.TABLE1
    ev = (f"Table I avg: ours {_fmt_paper(_paper_avg(t, 'ours', paper_dir))} vs ViViDex (w/ curriculum) "
          f"{_fmt_paper(_paper_avg(t, 'vividex_curriculum', paper_dir))}, ViViDex {_fmt_paper(_paper_avg(t, 'vividex', paper_dir))}")
    out = paired_claim(ok, "trajectory following beats trajectory mapping (both with the curriculum)", ev, t.sweep,
                       ("ours", "ours"), ("vividex_curriculum", "vividex_curriculum"))
    out += paired_claim(ok, "trajectory following beats trajectory mapping (ViViDex without curriculum)", ev, t.sweep,
                        ("ours", "ours"), ("vividex", "vividex"))
    return out


def reward_terms_matter(ok: pd.DataFrame, paper_dir=None) -> list[Line]:
    t = paper.TABLE2
    full = _paper_avg(t, "ablation_full", paper_dir)
    out = []
    for exp, label in t.rows:
        if exp == t.ours_exp:
            continue
        ev = f"Table II avg: full reward {_fmt_paper(full)} vs {label} {_fmt_paper(_paper_avg(t, exp, paper_dir))} (fixed pose)"
        term = label.replace("w/o ", "")
        out += paired_claim(ok, f"the {term} term matters (full reward beats {label})", ev, t.sweep,
                            (t.ours_exp, "full"), (exp, label))
    out += table2_ordering(ok, paper_dir)
    return out


def _kendall_tau(a: list[str], b: list[str]) -> float:
    pos = {k: i for i, k in enumerate(b)}
    n, s = len(a), 0
    for i in range(n):
        for j in range(i + 1, n):
            s += 1 if pos[a[i]] < pos[a[j]] else -1
    return s / (n * (n - 1) / 2) if n > 1 else math.nan


def table2_ordering(ok: pd.DataFrame, paper_dir=None) -> list[Line]:
    t = paper.TABLE2
    exps = [e for e, _ in t.rows]
    pv = {e: _paper_avg(t, e, paper_dir) for e in exps}
    paper_order = sorted(exps, key=lambda e: -(pv[e] if pv[e] is not None else -1))
    ev = "Table II avg order: " + " > ".join(f"{e} {_fmt_paper(pv[e])}" for e in paper_order)
    claim = "each reward term matters: the suite orders Table II's variants as the paper does"
    test = ("order of the variants' means over envs common to all four (mean of env means); holds if it is the "
            "paper's order; Kendall's tau against the paper's order beside it")
    rows = ok[(ok["sweep"] == t.sweep) & ok["exp"].isin(exps)]
    lines = []
    for budget, ref, g in _groups(rows):
        envs = set.intersection(*[set(g[g["exp"] == e]["env"]) for e in exps])
        if not envs:
            continue
        gg = g[g["env"].isin(envs)]
        means = {e: float(gg[gg["exp"] == e].groupby("env")["test_success_rate"].mean().mean() * 100) for e in exps}
        order = sorted(exps, key=lambda e: (-means[e], exps.index(e)))
        n_seeds = int(gg["seed"].nunique())
        value = (" > ".join(f"{e} {means[e]:.1f} %" for e in order) +
                 f" ({len(envs)} envs, ref {ref}); Kendall tau {_kendall_tau(order, paper_order):+.2f}")
        if all(v == 0 for v in means.values()):
            verdict, value = NOT_TESTABLE, value + "; every variant at 0 %"
        elif len(set(means.values())) < len(means):
            verdict, value = DOES_NOT_HOLD, value + "; tied means"
        else:
            verdict = HOLDS if order == paper_order else DOES_NOT_HOLD
        lines.append(Line(claim, ev, value, n_seeds, budget, verdict, test))
    return lines or [Line(claim, ev, f"no budget with all four variants in sweep `{t.sweep}`", 0, "–", NOT_TESTABLE, test)]


def _curriculum_runs(ok: pd.DataFrame) -> pd.DataFrame:
    """The curriculum figure's runs (chosen by their resolved config), in its own sweep."""
    return agg.curriculum_runs(ok[ok["sweep"] == paper.CURRICULUM_SWEEP])


def curriculum_beats_direct(ok: pd.DataFrame, paper_dir=None) -> list[Line]:
    def select(rows: pd.DataFrame, key: str) -> pd.DataFrame:
        return rows[rows["curriculum_mode"] == key]

    ev = "curriculum figure (sugar, two poses): direct training ends with a much lower success rate than every zeta"
    return paired_claim(_curriculum_runs(ok), "curriculum beats direct training", ev, paper.CURRICULUM_SWEEP,
                        ("curriculum", "curriculum (mean over the zetas run)"), ("direct", "direct"), select=select)


def _zeta_lines(results: agg.Results, ok: pd.DataFrame, claim: str, evidence: str, what: str,
                value_of: Callable[[pd.Series], float], sign: int) -> list[Line]:
    rows = _curriculum_runs(ok)
    rows = rows[(rows["curriculum_mode"] == "curriculum") & rows["zeta"].notna()]
    direction = "above" if sign > 0 else "below"
    test = (f"Spearman's rho of zeta and {what} over runs (ties averaged), {int(CI * 100)} % bootstrap over runs "
            f"({BOOTSTRAP} draws); holds if the interval is {direction} 0")
    lines = []
    for budget, ref, g in _groups(rows):
        vals = np.array([[float(r["zeta"]), value_of(r)] for _, r in g.iterrows()])
        n_seeds = int(g["seed"].nunique())
        per_zeta = ", ".join(f"{z:g}: {_fmt_value(vals[vals[:, 0] == z, 1])}" for z in sorted(set(vals[:, 0])))
        value = f"{what} per zeta {per_zeta} ({len(g)} runs, {g['env'].nunique()} envs, ref {ref})"
        if len(set(vals[:, 0])) < 2 or len(vals) < MIN_PAIRS:
            verdict, value = NOT_TESTABLE, value + f"; needs >= 2 zetas and >= {MIN_PAIRS} runs"
        elif len(set(vals[:, 1])) < 2:  # e.g. no run reached sigma = 1, or every run at 0 %
            verdict, value = NOT_TESTABLE, value + "; no run separates the zetas at this budget"
        else:
            rho = float(spearman(vals[:, 0], vals[:, 1]))
            lo, hi = spearman_ci(vals[:, 0], vals[:, 1])
            value += f"; rho {rho:+.2f} [{lo:+.2f}, {hi:+.2f}]"
            verdict = HOLDS if (lo > 0 if sign > 0 else hi < 0) else DOES_NOT_HOLD
        lines.append(Line(claim, evidence, value, n_seeds, budget, verdict, test))
    if not lines:
        lines.append(Line(claim, evidence, f"no zeta runs in sweep `{paper.CURRICULUM_SWEEP}`", 0, "–", NOT_TESTABLE, test))
    return lines


def _fmt_value(v: np.ndarray) -> str:
    if np.isinf(v).all():
        return "never"
    f = v[np.isfinite(v)]
    tail = f" ({int(np.isinf(v).sum())} never)" if np.isinf(v).any() else ""
    return (f"{np.mean(f):,.0f}" if np.abs(f).max() > 100 else f"{np.mean(f):.2f}") + tail


def zeta_claims(results: agg.Results, ok: pd.DataFrame, paper_dir=None) -> list[Line]:
    def reach(r: pd.Series) -> float:
        v = run_curves.sigma_reached_1(r, run_curves.load_curve(results.root / r["run_dir"]))
        return v if np.isfinite(v) else math.inf  # never reached ranks after every run that did

    ev_late = "curriculum figure: a lower zeta raises the noise level faster (the dot where sigma reaches 1 comes earlier)"
    ev_eff = ("curriculum figure: after sigma reaches 1, a higher zeta reaches a given success rate in fewer steps "
              "(suite measure: test success at sigma = 1 at the end of the same budget)")
    out = _zeta_lines(results, ok, "a higher zeta reaches sigma = 1 later", ev_late, "step where sigma reaches 1", reach, +1)
    out += _zeta_lines(results, ok, "a higher zeta learns more efficiently", ev_eff, "test success (0-1)",
                       lambda r: float(r["test_success_rate"]), +1)
    return out


def _selection_counts(sel: dict) -> tuple[np.ndarray, np.ndarray] | None:
    """(successes, trials) per task T1..T5 of a selection.json; None when its skills were not executed."""
    succ, trials = [], []
    for task in paper.TASKS:
        t = (sel.get("tasks") or {}).get(task)
        if not t:
            return None
        per = t.get("per_trial") or []
        if per and all(p.get("success") is not None for p in per):
            s, n = sum(bool(p["success"]) for p in per), len(per)
        elif t.get("success") is not None and t.get("trials"):
            s, n = int(t["success"]), int(t["trials"])
        else:
            return None
        succ.append(s)
        trials.append(n)
    return np.array(succ), np.array(trials)


def selection_beats_random(results: agg.Results, paper_dir=None) -> list[Line]:
    ref = paper.selection_success(paper_dir)
    pv = {b: np.mean([ref[(b, t)] for t in paper.TASKS if (b, t) in ref]) for b in ("vlm", "random")}
    ev = f"Table IV mean over T1-T5: VLM selection {pv['vlm']:.1f} % vs random selection {pv['random']:.1f} %"
    test = (f"pooled success over T1-T5, selector − random (percentage points); {int(CI * 100)} % bootstrap of trials "
            f"within each task ({BOOTSTRAP} draws); holds if the interval is above 0")
    sel = results.selection
    rnd = _selection_counts(sel["random"]) if "random" in sel else None
    lines = []
    for backend in sorted(b for b in sel if b != "random"):
        claim = f"selection ({backend}) beats random selection in execution"
        d = sel[backend]
        mine = _selection_counts(d)
        budget = f"policies {d.get('policies') or 'unknown'}"
        if mine is None or rnd is None:
            why = "skills not executed" if mine is None else "random selection's skills not executed"
            lines.append(Line(claim, ev, f"{why} (selection.json has no success per trial)", 0, budget, NOT_TESTABLE, test))
            continue
        rng = np.random.default_rng(RNG_SEED)
        (s1, n1), (s0, n0) = mine, rnd
        p1, p0 = s1.sum() / n1.sum(), s0.sum() / n0.sum()
        b1 = rng.binomial(n1, s1 / n1, size=(BOOTSTRAP, len(n1))).sum(axis=1) / n1.sum()
        b0 = rng.binomial(n0, s0 / n0, size=(BOOTSTRAP, len(n0))).sum(axis=1) / n0.sum()
        a = (1.0 - CI) / 2.0
        lo, hi = (float(np.quantile(100 * (b1 - b0), q)) for q in (a, 1 - a))
        value = (f"{backend} {100 * p1:.1f} % ({int(s1.sum())}/{int(n1.sum())}) vs random {100 * p0:.1f} % "
                 f"({int(s0.sum())}/{int(n0.sum())}); difference {_signed(100 * (p1 - p0))} [{_signed(lo)}, {_signed(hi)}]")
        if s1.sum() == 0 and s0.sum() == 0:
            verdict, value = NOT_TESTABLE, value + "; no trial succeeded with either selector"
        else:
            verdict = HOLDS if lo > 0 else DOES_NOT_HOLD
        lines.append(Line(claim, ev, value, 1, budget, verdict, test))  # one protocol run per selector
    if not lines:
        lines.append(Line("selection beats random selection in execution", ev, "no selection results", 0, "–", NOT_TESTABLE, test))
    return lines


# ------------------------------------------------------------------------------------------------ output


def claims_frame(results: agg.Results, paper_dir=None) -> pd.DataFrame:
    """Every claim line, in the paper's order of claims."""
    ok = _ok(results)
    lines = (following_beats_mapping(ok, paper_dir) + reward_terms_matter(ok, paper_dir)
             + curriculum_beats_direct(ok, paper_dir) + zeta_claims(results, ok, paper_dir)
             + selection_beats_random(results, paper_dir))
    return pd.DataFrame([ln.row() for ln in lines], columns=COLUMNS)


def claims_md(df: pd.DataFrame) -> str:
    counts = df["verdict"].value_counts()
    head = ["# The paper's claims, checked from this suite's results", "",
            "Generated by `make tables` from results/ (do not edit). Verdict rule, tests and intervals: "
            "`adadex/analysis/claims.py`. A verdict holds only for the budget and reference beside it; "
            "a small-budget line says nothing about the paper's 200M-step budget.", "",
            "Verdicts: " + ", ".join(f"{k} {int(counts.get(k, 0))}" for k in (HOLDS, DOES_NOT_HOLD, NOT_TESTABLE)), ""]
    rows = [[str(r.claim), str(r.paper_evidence), str(r.suite_value), str(r.n_seeds), str(r.budget), f"**{r.verdict}**"]
            for r in df.itertuples()]
    table = ["| claim | paper | this suite | seeds | budget | verdict |", "|:---|:---|:---|---:|:---|:---|"]
    table += ["| " + " | ".join(c.replace("|", "\\|") for c in r) + " |" for r in rows]
    tests = ["", "## Tests", ""] + [f"- {c}: {t}" for c, t in dict(zip(df["claim"], df["test"])).items()]
    return "\n".join(head + table + tests) + "\n"
