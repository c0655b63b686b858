"""The house rules of docs/CONTRACTS.md, read from the source (every import, function-local ones included):
data flows one way between the stages, no two modules import each other (directly or round a loop), and the
episode constants are defined once."""

from __future__ import annotations

import ast
import re
from collections import defaultdict
from pathlib import Path

PKG = Path(__file__).resolve().parents[1] / "adadex"

# Stage of each top-level unit (docs/CONTRACTS.md): a module may import only from its own stage or an earlier one.
BASE = ("geometry", "robot", "objects", "io", "optional", "provenance", "results", "run_logger", "interrupt", "data",
        "__init__", "__main__")
STAGES = {**{b: 0 for b in BASE}, "demos": 1, "retarget": 2, "envs": 3, "rewards": 3, "curriculum": 3, "config": 4, "run_config": 4,
          "rl": 4, "algos": 4, "train": 4, "run_identity": 4, "preflight": 4, "skills": 5, "deploy": 5, "analysis": 6, "matrix": 7}
# the one lazy back edge: a spec is data and builds its env only on request (EnvSpec.make -> make_env)
ALLOWED_BACK_EDGES = {("adadex.envs.spec", "adadex.envs.tasks")}


def _modules() -> dict[str, Path]:
    out = {}
    for p in PKG.rglob("*.py"):
        parts = list(p.relative_to(PKG.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = p
    return out


def _imports(path: Path) -> set[str]:
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            found.add(node.module)
            found.update(f"{node.module}.{a.name}" for a in node.names)
        elif isinstance(node, ast.Import):
            found.update(a.name for a in node.names)
    return found


def _stage(mod: str) -> int:
    top = mod.split(".")[1] if "." in mod else "__init__"
    return STAGES[top]


def _graph() -> dict[str, set[str]]:
    mods = _modules()
    return {m: {t for t in _imports(p) if t in mods and t != m} for m, p in mods.items()}


def test_every_unit_has_a_stage():
    tops = {m.split(".")[1] for m in _modules() if "." in m}
    assert tops <= set(STAGES), f"give these a stage in STAGES (and docs/CONTRACTS.md): {sorted(tops - set(STAGES))}"


def test_data_flows_one_way():
    bad = sorted(f"{m} imports {t}" for m, ts in _graph().items() for t in ts if _stage(t) > _stage(m))
    assert not bad, "imports from a later stage:\n" + "\n".join(bad)


def test_no_import_cycles():
    g = _graph()
    for a, b in ALLOWED_BACK_EDGES:
        g[a].discard(b)
    index, low, stack, on, cycles, counter = {}, {}, [], set(), [], [0]

    def visit(v: str) -> None:  # Tarjan's strongly connected components
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in sorted(g[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                cycles.append(sorted(comp))

    for v in sorted(g):
        if v not in index:
            visit(v)
    assert not cycles, f"modules that import each other (round a loop): {cycles}"


def test_episode_constants_are_defined_once():
    names = ("HORIZON", "CONTROL_FREQ", "SUCCESS_LIFT", "POS_NOISE_MAX", "YAW_NOISE_MAX_DEG")
    pat = re.compile(rf"^\s*({'|'.join(names)})\s*(:[^=]+)?=\s*[-\d.]")
    where = defaultdict(list)
    for m, p in _modules().items():
        for i, line in enumerate(p.read_text().splitlines(), start=1):
            hit = pat.match(line)
            if hit:
                where[hit.group(1)].append(f"{m}:{i}")
    assert {k: v for k, v in where.items()} == {n: [f"adadex.envs.spec:{i}"] for n, i in zip(names, _spec_lines(names))}


def _spec_lines(names) -> list[int]:
    lines = (PKG / "envs" / "spec.py").read_text().splitlines()
    return [next(i for i, ln in enumerate(lines, start=1) if ln.startswith(f"{n} =")) for n in names]


MAX_MODULE_LINES = 600  # one module per idea: a module past this has two (docs/CONTRACTS.md)


def test_no_module_is_over_the_line_limit():
    long = sorted(f"{m} ({n} lines)" for m, p in _modules().items()
                  if (n := len(p.read_text().splitlines())) > MAX_MODULE_LINES)
    assert not long, f"split these modules (over {MAX_MODULE_LINES} lines): {long}"
