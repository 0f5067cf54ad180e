"""The transfer analysis as one job: every transfer of the transfer runs read and paired, each pair measured,
the paired statistics, the figures and the report, returned as JobOutputs (selfexp.analysis.outputs writes
them and logs them to the dashboard). The science it uses is in selfexp.analysis.transfer and
selfexp.analysis.interventions."""

from __future__ import annotations

import math
from collections import defaultdict
from dataclasses import asdict
from pathlib import Path

import numpy as np
import yaml

from selfexp.analysis.config import AnalysisConfig
from selfexp.analysis.figures.style import to_png
from selfexp.analysis.figures.transfers import fig_advantage, fig_transfer_curves
from selfexp.analysis.outputs import JobOutputs
from selfexp.analysis.report import FigureEntry, build_report, html_table, verdict_list
from selfexp.analysis.tables import csv_bytes, jsonable
from selfexp.analysis.transfer import (
    METRICS,
    PAIRS_FILE,
    RESULTS_FILE,
    RESULTS_SCHEMA,
    UNPAIRED_FILE,
    SourceReference,
    Transfer,
    comparison_statistics,
    load_transfers,
    pair_rows,
    pair_up,
    stats_table,
    transfer_block,
    window_of,
)
from selfexp.subnet.errors import AnalysisError
from selfexp.timing import StageTimer


def analyse(cfg: AnalysisConfig, paths: list[Path], timer: StageTimer) -> JobOutputs:
    """Read, pair, measure and test every transfer of `paths`; render the figures and the report in memory."""
    with timer.stage("discovery"):
        transfers = [t for p in paths for t in load_transfers(p)]
    if not transfers:
        raise AnalysisError(f"no finished transfer in {len(paths)} transfer run(s): train them first")
    with timer.stage("statistics"):
        pairs, unpaired = pair_up(transfers)
        rows = pair_rows(pairs, cfg, SourceReference(Path(cfg.runs_root)))
        stats = comparison_statistics(rows, cfg)
        srows = stats_table(stats)
    verdicts = [v for c in stats.values() for v in c["verdicts"]]
    if not pairs:
        verdicts = [
            f"no matched pairs among {len(transfers)} transfer(s): nothing to test (see the unpaired table)"
        ]
    with timer.stage("figures"):
        figures = transfer_figures(cfg, transfers, rows, stats)
    results = results_record(cfg, paths, transfers, rows, stats, verdicts, unpaired)
    with timer.stage("report"):
        results["timing_s"] = dict(timer.seconds)
        html_text = report_html(cfg, results, rows, srows, unpaired, figures, timer)
    return JobOutputs(
        name="transfer_analysis",
        tags=["analysis", "transfer"],
        config=jsonable(asdict(cfg)),
        stats=results,
        stats_file=RESULTS_FILE,
        report_html=html_text,
        files={PAIRS_FILE: csv_bytes(rows), UNPAIRED_FILE: csv_bytes(unpaired)},
        figures=figures,
        summary=dashboard_summary(results),
        tables=dashboard_tables(verdicts, srows, rows, unpaired),
        verdicts=verdicts,
    )


def transfer_figures(
    cfg: AnalysisConfig, transfers: list[Transfer], rows: list[dict], stats: dict
) -> list[FigureEntry]:
    """The paired learning curves per family and each comparison's advantages, as PNG bytes."""
    figures = [
        FigureEntry(
            f"transfer_curves_{family}",
            f"Paired learning curves per transition ({family}): faint = one transfer, bold = mean over "
            "transfers, returns normalised per transition as (r − P1)/(P99 − P1) over all of its transfers "
            "(display only); dotted lines = the evaluation window.",
            to_png(fig_transfer_curves(curves, [w * transfers[0].budget for w in cfg.transfer.window])),
        )
        for family, curves in normalised_curves(transfers, cfg.transfer.window).items()
    ]
    figures += [
        FigureEntry(
            f"advantage_{name}",
            f"{c['primary']} vs {c['reference']}: each pair's metric (dots; + = {c['primary']} better) per "
            f"transition and pooled, with the mean and its {100 * (1 - 2 * cfg.transfer.alpha):g}% bootstrap CI; "
            "ties and unreached levels are left out.",
            to_png(fig_advantage([r for r in rows if r["comparison"] == name], c["metrics"], METRICS)),
        )
        for name, c in stats.items()
    ]
    return figures


def results_record(cfg, paths, transfers, rows, stats, verdicts, unpaired) -> dict:
    """interventions.json: the settings, the runs, the counts, every comparison's statistics and the verdicts."""
    run_rows = [
        {
            "run": f"{p.parent.name}/{p.name}",
            **{k: v for k, v in (transfer_block(p) or {}).items() if isinstance(v, str | int | float)},
            "transfers": sum(t.run == p for t in transfers),
            "path": str(p),
        }
        for p in paths
    ]
    results = {
        "schema": RESULTS_SCHEMA,
        "settings": asdict(cfg.transfer) | {"seed": cfg.seed},
        "runs": run_rows,
        "transfers": len(transfers),
        "pairs": len(rows),
        "comparisons": stats,
        "verdicts": verdicts,
        "unpaired": unpaired,
    }
    return results


def normalised_curves(transfers: list[Transfer], window: list[float]) -> dict:
    """Per family and transition, per intervention: the grid and the curves as (r - P1)/(P99 - P1), for display."""
    by: defaultdict[str, defaultdict[str, list[Transfer]]] = defaultdict(lambda: defaultdict(list))
    for t in transfers:
        by[t.family][t.transition].append(t)
    out: dict = {}
    for family, trans in sorted(by.items()):
        out[family] = {}
        for transition, ts in sorted(trans.items()):
            lo = min(window_of(t, window)[0] for t in ts)
            hi = max(window_of(t, window)[1] for t in ts)
            grid = np.linspace(lo, hi, 200)
            raw = {t_id: np.interp(grid, t.steps, t.returns) for t_id, t in enumerate(ts)}
            p1, p99 = np.percentile(np.concatenate(list(raw.values())), [1, 99])
            span = p99 - p1 if p99 > p1 else 1.0
            curves: defaultdict[str, list[np.ndarray]] = defaultdict(list)
            for t_id, t in enumerate(ts):
                curves[t.intervention].append((raw[t_id] - p1) / span)
            out[family][transition] = {
                "grid": grid,
                "curves": {k: np.array(v) for k, v in sorted(curves.items())},
            }
    return out


def report_html(cfg, results, rows, srows, unpaired, figures, timer) -> str:
    tr = cfg.transfer
    intro = [
        f"{len(results['runs'])} transfer run(s), {results['transfers']} transfer(s), {len(rows)} matched pair(s), "
        f"{len(unpaired)} unpaired transfer(s).",
        f"Window: {tr.window[0]:g}–{tr.window[1]:g} of each transfer's budget; ties: ends within {tr.tie:g} return "
        f"units; steps-to-level: {tr.fraction:g} of the way from the random-action return to the reference return; "
        f"{tr.resamples} bootstrap resamples (seed {cfg.seed}); one-sided tests at α = {tr.alpha:g}.",
    ]
    lead = [
        "<h2>Interventions: paired transfer statistics</h2>",
        verdict_list(results["verdicts"]),
        *[f for f in figures if f.name.startswith("advantage_")],
        "<p>All three metrics are in % and positive when the first-named condition does better: the horizontal "
        "advantage is the authors' rule (last upward crossing of the loser's final level, % of the window's end); "
        "the area between curves is the mean gap over the window in % of the reference improvement over random; "
        "the steps advantage is how much sooner the level was first reached, in % of the window's end.</p>",
        html_table(list(srows[0]), srows) if srows else "<p>No pair to test.</p>",
    ]
    sections = [
        (
            "Pairs",
            html_table(list(rows[0]), rows, cfg.report_max_rows) if rows else "<p>No matched pairs.</p>",
        ),
        (
            "Unpaired transfers (not in any statistic)",
            html_table(list(unpaired[0]), unpaired, cfg.report_max_rows)
            if unpaired
            else "<p>None: every transfer has its partner.</p>",
        ),
        (
            "Transfer runs",
            html_table(list(dict.fromkeys(k for r in results["runs"] for k in r)), results["runs"]),
        ),
        ("Time per stage (s)", html_table(["stage", "seconds"], [[k, v] for k, v in timer.seconds.items()])),
    ]
    return build_report(
        title="selfexp transfer analysis: freeze and lesion interventions",
        intro=intro,
        sections=sections,
        figures=[f for f in figures if not f.name.startswith("advantage_")],
        config_yaml=yaml.safe_dump(jsonable(asdict(cfg)), sort_keys=False),
        lead=lead,
    )


def dashboard_summary(results: dict) -> dict[str, float]:
    """The run summary: every comparison's metric statistics per scope."""
    metrics = {}
    for name, c in results["comparisons"].items():
        for metric, scopes in c["metrics"].items():
            for scope, s in scopes.items():
                tag = scope.replace("→", "_to_")
                for key in ("n", "mean", "ci_low", "ci_high", "cohen_dz", "bootstrap_share_positive",
                            "wilcoxon_p", "sign_p", "t_p"):  # fmt: skip
                    if math.isfinite(s[key]):
                        metrics[f"interventions/{name}/{metric}/{tag}/{key}"] = s[key]
    return metrics


def dashboard_tables(verdicts, srows, rows, unpaired) -> dict[str, tuple[list, list[list]]]:
    """The dashboard's tables: the verdicts, the statistics, the pairs and the unpaired transfers."""
    tables = {"tables/intervention_verdicts": (["verdict"], [[v] for v in verdicts])}
    for name, table in (
        ("tables/intervention_statistics", srows),
        ("tables/intervention_pairs", rows),
        ("tables/intervention_unpaired", unpaired),
    ):
        if table:
            tables[name] = (list(table[0]), [[jsonable(v) for v in r.values()] for r in table])
    return tables
