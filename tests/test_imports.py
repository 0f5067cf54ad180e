"""The import graph: training and the monitor stay off the analysis app, and selfexp's modules form no cycle."""

from __future__ import annotations

import ast
import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

# what a training process loads: the runners, the monitor and its settings (SelfMonitor resolves them at start)
TRAINING_SIDE = """
import json, sys, types
import selfexp.training.app, selfexp.training.experiment, selfexp.training.transfer_plan, selfexp.monitor
from selfexp.config import MonitorConfig
selfexp.monitor.settings_for(types.SimpleNamespace(monitor=MonitorConfig(), study=None))
print(json.dumps(sorted(m for m in sys.modules if m.startswith(("selfexp.analysis", "matplotlib")))))
"""


@pytest.mark.parametrize("code", [TRAINING_SIDE], ids=["training_and_monitor"])
def test_training_and_the_monitor_do_not_load_the_analysis_app_or_matplotlib(code):
    proc = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True)
    assert json.loads(proc.stdout.strip().splitlines()[-1]) == []


# what the three apps load before they check their config: a refused command answers before the heavy libraries
# load (PyTorch alone takes seconds to import)
CONFIG_SIDE = """
import json, sys
import selfexp.config, selfexp.training.app, selfexp.study, selfexp.sweeps, selfexp.interrupt
import selfexp.analysis.cli, selfexp.analysis.study, selfexp.analysis.callbacks, selfexp.hardware.app
print(json.dumps(sorted(m for m in ("torch", "tensordict", "torchrl", "scipy", "matplotlib") if m in sys.modules)))
"""


def test_the_apps_check_their_config_before_pytorch_scipy_or_matplotlib_load():
    proc = subprocess.run(
        [sys.executable, "-c", CONFIG_SIDE], cwd=ROOT, capture_output=True, text=True, check=True
    )
    assert json.loads(proc.stdout.strip().splitlines()[-1]) == []


def module_graph(package: Path) -> dict[str, set[str]]:
    """Each module of `package` (a folder) -> the modules of the package it imports, at any depth of its code."""
    files = {}
    for path in package.rglob("*.py"):
        parts = list(path.relative_to(package.parent).with_suffix("").parts)
        files[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    graph = {}
    for name, path in files.items():
        out = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                out |= {a.name for a in node.names if a.name in files}
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module in files:
                # `from pkg import mod` imports the module pkg.mod; `from mod import name` the module mod
                out |= {f"{node.module}.{a.name}" if f"{node.module}.{a.name}" in files else node.module
                        for a in node.names}  # fmt: skip
        graph[name] = out - {name}
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (each holds an import cycle)."""
    order, low, stack, found = {}, {}, [], []

    def visit(v: str) -> None:
        order[v] = low[v] = len(order)
        stack.append(v)
        for w in graph.get(v, ()):
            if w not in order:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in stack:
                low[v] = min(low[v], order[w])
        if low[v] == order[v]:
            comp = []
            while not comp or comp[-1] != v:
                comp.append(stack.pop())
            if len(comp) > 1:
                found.append(sorted(comp))

    for v in sorted(graph):
        if v not in order:
            visit(v)
    return found


def test_the_cycle_check_finds_a_cycle(tmp_path):
    pkg = tmp_path / "pkg"
    (pkg / "sub").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "a.py").write_text("from pkg.sub import b\n")
    (pkg / "sub" / "__init__.py").write_text("")
    (pkg / "sub" / "b.py").write_text("def f():\n    import pkg.c\n")  # a lazy import is an arrow too
    (pkg / "c.py").write_text("from pkg.a import x\n")
    assert module_graph(pkg)["pkg.a"] == {"pkg.sub.b"}
    assert cycles(module_graph(pkg)) == [["pkg.a", "pkg.c", "pkg.sub.b"]]


def test_selfexp_has_no_import_cycle_and_no_arrow_from_training_into_the_analysis_app():
    graph = module_graph(ROOT / "selfexp")
    assert cycles(graph) == []
    into_analysis = {
        (m, t)
        for m, targets in graph.items()
        if m.startswith(("selfexp.training", "selfexp.subnet")) or m == "selfexp.monitor"
        for t in targets
        if t == "selfexp.analysis" or t.startswith("selfexp.analysis.")
    }
    assert into_analysis == set()
