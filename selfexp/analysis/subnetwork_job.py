"""The subnetwork analysis of training runs as one job: the τ-independent structure once, each τ's tables and §S6
tests, continual against the controls, the robustness table, the figures and the report, returned as JobOutputs
(selfexp.analysis.outputs writes them and logs them to the dashboard)."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import asdict, dataclass, replace

import yaml

from selfexp import continual_world
from selfexp.analysis import robustness as R
from selfexp.analysis.comparison import compare_conditions, table_rows, terminal_summary
from selfexp.analysis.config import AnalysisConfig, VariantConfig
from selfexp.analysis.outputs import JobOutputs
from selfexp.analysis.subnetwork_report import render_figures, report_html, stats_rows
from selfexp.analysis.summary import delta_statistics, tau_summary_rows
from selfexp.analysis.tables import csv_bytes, jsonable
from selfexp.robot_kinds import ROBOT_KINDS
from selfexp.subnet.rows import ALL_LAYERS, checkpoint_rows, labels_for_tau, transition_rows
from selfexp.subnet.runs import CONTINUAL, CONTROL, RunInfo
from selfexp.subnet.settings import STATE_POOLS
from selfexp.subnet.structure import Structure, compute_structure
from selfexp.timing import StageTimer

STATS_FILE = "stats.json"
CHECKPOINT_TABLE = "checkpoints.csv"
TRANSITION_TABLE = "transitions.csv"
TAU_TABLE = "tau_summary.csv"
STATS_SCHEMA = "selfexp-analysis/1"


@dataclass
class TauTables:
    """Every τ's checkpoint and transition rows, the τ summary, the §S6 tests per τ, and the main τ's own."""

    ckpt_rows: list[dict]
    trans_rows: list[dict]
    tau_rows: list[dict]
    by_tau: dict[str, dict]
    main: dict


def scopes_of(structure: Structure) -> list[str]:
    """Per-layer scopes, plus the across-layer scope when more than one layer is analysed."""
    return list(structure.layer_names) + ([ALL_LAYERS] if len(structure.layers) > 1 else [])


def default_min_source_cycle(structure) -> int:
    """30 % of the analysed runs' cycles, rounded down: the paper's "source cycle > 15" of 50 cycles."""
    cycles = 1 + max(rec.ckpt.cycle for rec in structure.checkpoints)
    return int(0.3 * cycles)


def robustness_pools(runs: list[RunInfo], pool_runs: list[RunInfo]) -> list[str]:
    """The pool choices that apply to these runs: `continual` needs a continual run, `named` named runs."""
    return [
        p
        for p in STATE_POOLS
        if (p != "continual" or any(r.condition == CONTINUAL for r in runs)) and (p != "named" or pool_runs)
    ]


def run_info_rows(runs: list[RunInfo], structure: Structure) -> list[dict]:
    """One row per analysed run: where it is, what it trained, how much of it the analysis used."""
    rows = []
    for r_i, run in enumerate(runs):
        ids = {c for c, rec in enumerate(structure.checkpoints) if rec.run == r_i}
        rows.append(
            {
                "run": run.label,
                "condition": run.condition,
                "robot": run.robot,
                "curriculum": run.curriculum,
                "seed": run.manifest.seed,
                "checkpoints": len(run.checkpoints),
                "transitions": sum(1 for s, _ in structure.transitions if s in ids),
                "path": str(run.path),
            }
        )
    return rows


def forward_transfer_of(runs: list[RunInfo]) -> dict | None:
    """The arm's Continual World forward transfer of every continual run against the analysed single-task
    controls of the same task (selfexp.continual_world); None for robots without task success."""
    kind = ROBOT_KINDS.get(runs[0].robot)
    if kind is None or not kind.reports_success:
        return None
    controls = {r.label: r.path for r in runs if r.condition == CONTROL}
    return {
        r.label: continual_world.forward_transfer_metrics(r.path, controls)
        for r in runs
        if r.condition == CONTINUAL
    }


def structure_maker(cfg, runs, pool_runs, imported, timer) -> Callable[[str], Structure]:
    """The τ-independent structure of the runs for one state pool (the robustness table asks for each pool)."""

    def structure_for(pool: str) -> Structure:
        return compute_structure(
            runs,
            layers=cfg.layers,
            num_states=cfg.num_states,
            seed=cfg.seed,
            min_std=cfg.min_std,
            two_neighbour=cfg.variant.checkpoint_matching == "two_neighbour",
            require_behavior_change=cfg.require_behavior_change,
            device=cfg.device,
            timer=timer,
            progress=cfg.progress,
            state_pool=pool,
            pool_runs=pool_runs,
            user_states=imported.states if imported else None,
        )

    return structure_for


def tau_tables(cfg: AnalysisConfig, structure: Structure, scopes: list[str], timer: StageTimer) -> TauTables:
    """Each τ's subnetworks, tables and §S6 tests; the main τ's are kept apart for the figures and report."""
    t = TauTables([], [], [], {}, {})
    for tau in cfg.taus:
        with timer.stage("subnetworks"):
            labels = labels_for_tau(structure, tau)
            c_rows = checkpoint_rows(structure, labels, tau)
            t_rows = transition_rows(
                structure,
                labels,
                tau,
                side=cfg.variant.subnetwork_side,
                min_source_cycle=cfg.min_source_cycle,
            )
        with timer.stage("statistics"):
            t.by_tau[f"{tau:g}"] = delta_statistics(
                t_rows,
                scopes=scopes,
                benchmark=cfg.benchmark,
                confidence=cfg.confidence,
                resamples=cfg.bootstrap_resamples,
                seed=cfg.seed,
            )
            t.tau_rows += tau_summary_rows(
                c_rows, t_rows, tau, scopes=scopes, min_source_cycle=cfg.min_source_cycle
            )
        t.ckpt_rows += c_rows
        t.trans_rows += t_rows
        if math.isclose(tau, cfg.tau):
            t.main = {
                "labels": labels,
                "ckpt_rows": c_rows,
                "trans_rows": t_rows,
                "stats": t.by_tau[f"{tau:g}"],
            }
    return t


def stats_record(cfg, runs, structure, imported, comparison, forward, t: TauTables, robust) -> dict:
    """stats.json: the settings, the runs, the comparison, the §S6 tests per τ and the robustness table."""
    return {
        "schema": STATS_SCHEMA,
        "tau": cfg.tau,
        "taus": cfg.taus,
        "variant": asdict(cfg.variant),
        "robot": runs[0].robot,
        "layers": structure.layer_names,
        "num_states": structure.num_states,
        "state_pool": {
            "choice": structure.state_pool,
            "runs": structure.pool_runs,
            "size": structure.pool_size,
            "sizes": structure.pool_sizes,
        },
        "sampled_with_replacement": structure.sampled_with_replacement,
        "min_source_cycle": cfg.min_source_cycle,
        "seed": cfg.seed,
        "runs": run_info_rows(runs, structure),
        # imported checkpoints: each file's format, layout and sha256, and where the states came from
        **({"imported": imported.record} if imported else {}),
        "comparison": comparison,
        **({"forward_transfer": forward} if forward is not None else {}),
        "main": t.main["stats"],
        "by_tau": t.by_tau,
        "tau_summary": t.tau_rows,
        **({"robustness": {"rows": robust, "counts": R.verdict_counts(robust)}} if cfg.robustness else {}),
    }


def robustness_table(cfg, runs, pool_runs, structure, structure_for, scopes, timer, variants) -> list[dict]:
    """The run-level comparison again under every state pool, variant and τ ([] where robustness is off)."""
    if not cfg.robustness:
        return []
    with timer.stage("robustness"):
        return R.robustness_rows(
            runs,
            lambda pool: structure if pool == cfg.state_pool else structure_for(pool),
            pools=[cfg.state_pool] if cfg.states else robustness_pools(runs, pool_runs),
            variants=variants or [cfg.variant],
            taus=sorted({round(float(x), 6) for x in [*cfg.robustness_taus, cfg.tau]}),
            scopes=scopes,
            min_source_cycle=cfg.min_source_cycle,
            level=cfg.comparison_level,
        )


def analyse(
    cfg: AnalysisConfig,
    runs: list[RunInfo],
    pool_runs: list[RunInfo],
    imported,
    timer: StageTimer,
    variants: list[VariantConfig] | None = None,
) -> JobOutputs:
    """The whole subnetwork analysis of `runs` in memory (`imported`: other people's checkpoints and states)."""
    structure_for = structure_maker(cfg, runs, pool_runs, imported, timer)
    structure = structure_for(cfg.state_pool)
    if cfg.min_source_cycle is None:
        cfg = replace(cfg, min_source_cycle=default_min_source_cycle(structure))
    scopes = scopes_of(structure)
    t = tau_tables(cfg, structure, scopes, timer)
    with timer.stage("statistics"):
        comparison = compare_conditions(
            runs,
            t.main["ckpt_rows"],
            t.main["trans_rows"],
            scopes=scopes,
            min_source_cycle=cfg.min_source_cycle,
            level=cfg.comparison_level,
        )
        forward = forward_transfer_of(runs)
    robust = robustness_table(cfg, runs, pool_runs, structure, structure_for, scopes, timer, variants)
    with timer.stage("figures"):
        figures = render_figures(
            structure,
            t.main["labels"],
            t.main["ckpt_rows"],
            t.main["trans_rows"],
            t.tau_rows,
            comparison,
            tau=cfg.tau,
            min_source_cycle=cfg.min_source_cycle,
            sweep=len(cfg.taus) > 1,
        )
    stats = stats_record(cfg, runs, structure, imported, comparison, forward, t, robust)
    with timer.stage("report"):
        stats["timing_s"] = dict(timer.seconds)
        config_yaml = yaml.safe_dump(asdict(cfg), sort_keys=False)
        html = report_html(
            cfg, stats, structure, runs, t.main, t.tau_rows, figures, config_yaml, timer, robust
        )
    return JobOutputs(
        name=f"analysis__{stats['robot']}__tau{cfg.tau:g}",
        tags=["analysis", cfg.variant.name, stats["robot"]],
        config=jsonable(asdict(cfg)),
        stats=stats,
        stats_file=STATS_FILE,
        report_html=html,
        files=table_files(cfg, t, robust),
        figures=figures,
        series=tau_series(stats, t.tau_rows),
        summary=dashboard_summary(stats, t.main),
        tables=dashboard_tables(stats, t.main),
        verdicts=verdict_lines(comparison, robust, forward),
    )


def table_files(cfg: AnalysisConfig, t: TauTables, robust: list[dict]) -> dict[str, bytes]:
    """The job's csv tables: every τ's checkpoint and transition rows, the τ summary and the robustness table."""
    tables = {CHECKPOINT_TABLE: t.ckpt_rows, TRANSITION_TABLE: t.trans_rows, TAU_TABLE: t.tau_rows}
    if cfg.robustness:
        tables[R.ROBUSTNESS_TABLE] = robust
    return {name: csv_bytes(rows) for name, rows in tables.items()}


def verdict_lines(comparison: dict, robust: list[dict], forward: dict | None) -> list[str]:
    """The terminal's verdicts: continual against the controls, the robustness counts, the forward transfer."""
    return [terminal_summary(comparison), *R.summary_lines(robust)] + [
        f"{label}: {line}"
        for label, ft in (forward or {}).items()
        for line in continual_world.forward_transfer_lines(ft)
    ]


# ------------------------------------------------------------------------------------------ the dashboard's values
def tau_series(stats: dict, tau_rows: list[dict]) -> list[dict[str, float]]:
    """One step per τ: the sizes and Δ of each condition and layer (the dashboard's τ sweep)."""
    series = []
    for tau in stats["taus"]:
        metrics = {"tau_sweep/tau": tau}
        for r in (r for r in tau_rows if r["tau"] == tau):
            prefix = f"tau_sweep/{r['condition']}/{r['layer']}"
            for key in ("delta_mean", "self_size_mean", "task_size_mean"):
                if math.isfinite(r[key]):
                    metrics[f"{prefix}/{key}"] = r[key]
        series.append(metrics)
    return series


def dashboard_summary(stats: dict, main: dict) -> dict[str, float]:
    """The run summary: the main τ's §S6 tests, the comparison's means and tests, the arm's forward transfer."""
    metrics = {}
    for cond, scopes in main["stats"]["conditions"].items():
        for scope, s in scopes.items():
            for key in ("n", "mean", "sd", "se", "z", "log10_p", "z_benchmark", "lower_bound_one_sided"):
                v = s[key]
                if isinstance(v, int | float) and math.isfinite(v):
                    metrics[f"analysis/{cond}/{scope}/delta_{key}"] = v
    for scope, sc in stats["comparison"]["scopes"].items():
        for cond, s in sc["summary"].items():
            for key, v in s.items():
                if math.isfinite(v["mean"]):
                    metrics[f"comparison/{scope}/{cond}/{key}"] = v["mean"]
        for name, test in sc["tests"].items():
            for key in ("diff", "low", "high", "p"):
                if math.isfinite(test[key]):
                    metrics[f"comparison/{scope}/{name.replace(' ', '')}/{key}"] = test[key]
    for label, ft in stats.get("forward_transfer", {}).items():
        for c in ft.get("cycles", []):
            values = {task: r["value"] for task, r in c["tasks"].items()} | {
                "mean": c["mean_forward_transfer"]
            }
            for task, v in values.items():
                if v is not None:
                    metrics[f"forward_transfer/{label}/cycle{c['cycle']}/{task}"] = v
    return metrics


def dashboard_tables(stats: dict, main: dict) -> dict[str, tuple[list, list[list]]]:
    """The dashboard's tables: the §S6 tests, the verdicts, the comparison and the main τ's rows."""
    tables = {}
    srows = stats_rows(main["stats"])
    if srows:
        tables["tables/delta_statistics"] = (list(srows[0]), [list(r.values()) for r in srows])
    tables["tables/verdicts"] = (["verdict"], [[v] for v in stats["comparison"]["verdicts"]])
    cond_rows, test_rows = table_rows(stats["comparison"])
    for name, rows in (
        ("tables/comparison_conditions", cond_rows),
        ("tables/comparison_tests", test_rows),
        ("tables/checkpoints", main["ckpt_rows"]),
        ("tables/transitions", main["trans_rows"]),
    ):
        if rows:
            tables[name] = (list(rows[0]), [[jsonable(v) for v in r.values()] for r in rows])
    return tables
