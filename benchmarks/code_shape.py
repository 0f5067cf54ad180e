"""The code's shape against issue 25's limits: modules over ~400 lines, classes over ~250, functions over ~60,
import cycles among selfexp's modules and imports from the training side into the analysis app.

    python benchmarks/code_shape.py [--out benchmarks/results/code_shape.json]

Prints one table per limit and writes the same as JSON. Imports are read with `ast` (module level and inside
functions alike: a deferred import is still an arrow); cycles are the strongly connected components of the
import graph (scipy.sparse.csgraph) with more than one module.
"""

from __future__ import annotations

import argparse
import ast
import json
from pathlib import Path

import numpy as np
from scipy.sparse import csr_array
from scipy.sparse.csgraph import connected_components

ROOT = Path(__file__).resolve().parents[1]
LIMITS = {"module": 400, "class": 250, "function": 60}
# the training side may not import the analysis app (issue 25): these prefixes on either side
TRAINING_SIDE = ("selfexp.training", "selfexp.monitor")
ANALYSIS_APP = "selfexp.analysis"


def module_name(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _resolve(node: ast.ImportFrom, here: str, is_pkg: bool) -> str:
    if not node.level:
        return node.module or ""
    base = here.split(".") if is_pkg else here.split(".")[:-1]
    base = base[: len(base) - (node.level - 1)]
    return ".".join([*base, node.module] if node.module else base)


def imports_of(path: Path, name: str, known: set[str]) -> set[str]:
    """The selfexp modules one module imports (a `from pkg import mod` names the submodule where one exists)."""
    out: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            mod = _resolve(node, name, path.name == "__init__.py")
            subs = {f"{mod}.{a.name}" for a in node.names if f"{mod}.{a.name}" in known}
            out |= subs or {mod}
    return {m for m in out if m in known and m != name}


def sizes(path: Path, name: str) -> list[dict]:
    """Every class and function over its limit in one module (with its line span)."""
    found = []
    for node in ast.walk(ast.parse(path.read_text())):
        kind = "class" if isinstance(node, ast.ClassDef) else None
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
            kind = "function"
        if kind:
            n = node.end_lineno - node.lineno + 1
            if n > LIMITS[kind]:
                found.append({"kind": kind, "name": f"{name}.{node.name}", "lines": n, "at": node.lineno})
    return found


def measure(package: str = "selfexp") -> dict:
    paths = sorted((ROOT / package).rglob("*.py"))
    names = {p: module_name(p) for p in paths}
    known = set(names.values())
    graph = {names[p]: imports_of(p, names[p], known) for p in paths}
    order = sorted(graph)
    index = {m: i for i, m in enumerate(order)}
    rows = [index[a] for a, bs in graph.items() for _ in bs]
    cols = [index[b] for bs in graph.values() for b in bs]
    adj = csr_array((np.ones(len(rows)), (rows, cols)), shape=(len(order), len(order)))
    _, label = connected_components(adj, directed=True, connection="strong")
    cycles = [sorted(order[i] for i in np.flatnonzero(label == c)) for c in np.unique(label)]
    cycles = [c for c in cycles if len(c) > 1]
    long_modules = [
        {"kind": "module", "name": names[p], "lines": n}
        for p in paths
        if (n := len(p.read_text().splitlines())) > LIMITS["module"]
    ]
    over = sorted(long_modules + [s for p in paths for s in sizes(p, names[p])], key=lambda r: -r["lines"])
    crossing = sorted(
        f"{a} -> {b}"
        for a, bs in graph.items()
        if a.startswith(TRAINING_SIDE)
        for b in bs
        if b.startswith(ANALYSIS_APP)
    )
    return {"limits": LIMITS, "modules": len(paths), "over_limit": over, "import_cycles": cycles,
            "training_to_analysis": crossing}  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results" / "code_shape.json")
    args = ap.parse_args()
    result = measure()
    print(f"{result['modules']} modules; limits: " + ", ".join(f"{k} {v} lines" for k, v in LIMITS.items()))
    print(f"\n{'over the limit':<58} {'kind':<9} {'lines':>5}")
    for r in result["over_limit"]:
        print(f"{r['name']:<58} {r['kind']:<9} {r['lines']:>5}")
    print(f"\nimport cycles: {len(result['import_cycles'])}")
    for c in result["import_cycles"]:
        print("  " + " <-> ".join(c))
    print(f"imports from the training side into the analysis app: {len(result['training_to_analysis'])}")
    for line in result["training_to_analysis"]:
        print("  " + line)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=1) + "\n")
    print(f"\nwrote {args.out}")


if __name__ == "__main__":
    main()
