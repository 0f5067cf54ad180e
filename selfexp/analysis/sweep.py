"""Tau sensitivity across the jobs of a `-m tau=...` multirun: S1/S2 from each job's stats.json."""

from __future__ import annotations

import math
from pathlib import Path

from selfexp.analysis.figures.style import to_png
from selfexp.analysis.figures.tau import fig_tau_delta, fig_tau_sizes
from selfexp.analysis.report import FigureEntry, build_report, html_table
from selfexp.analysis.tables import csv_bytes
from selfexp.io import atomic_write_bytes, read_json

SWEEP_DIR = "tau_sweep"


def _restore(v):
    return math.nan if v is None else v


def collect_tau_rows(sweep_dir: Path) -> dict[str, list[dict]]:
    """The tau summary rows of every finished job below `sweep_dir`, grouped by analysis variant."""
    groups: dict[str, list[dict]] = {}
    for stats_path in sorted(sweep_dir.glob("*/stats.json")):
        stats = read_json(stats_path)
        if not isinstance(stats, dict) or "tau_summary" not in stats:
            continue
        variant = str(stats.get("variant", {}).get("name", "default"))
        for row in stats["tau_summary"]:
            groups.setdefault(variant, []).append({k: _restore(v) for k, v in row.items()})
    return groups


def write_tau_sweep(sweep_dir: Path) -> list[Path]:
    """Write S1/S2, the combined table and a report into `<sweep_dir>/tau_sweep` (skipped below two tau values)."""
    written: list[Path] = []
    for variant, rows in collect_tau_rows(Path(sweep_dir)).items():
        taus = sorted({r["tau"] for r in rows})
        if len(taus) < 2:
            continue
        out = Path(sweep_dir) / SWEEP_DIR / variant
        figs = [
            FigureEntry(
                "s1_tau_sizes", "Self and task sizes against tau (paper S1).", to_png(fig_tau_sizes(rows))
            ),
            FigureEntry(
                "s2_tau_delta",
                "Mean Δ against tau, 95% normal band (paper S2).",
                to_png(fig_tau_delta(rows)),
            ),
        ]
        rows = sorted(rows, key=lambda r: (r["tau"], r["condition"], r["layer"]))
        html_text = build_report(
            title=f"selfexp tau sweep ({variant})",
            intro=[
                f"{len(taus)} tau values from the jobs of {sweep_dir}: {', '.join(f'{t:g}' for t in taus)}."
            ],
            sections=[("τ summary", html_table(list(rows[0]), rows))],
            figures=figs,
            config_yaml=f"sweep folder: {sweep_dir}\nvariant: {variant}\n",
        )
        for name, data in [
            *[(f"{f.name}.png", f.png) for f in figs],
            ("tau_summary.csv", csv_bytes(rows)),
            ("report.html", html_text.encode()),
        ]:
            atomic_write_bytes(out / name, data)
            written.append(out / name)
    return written
