"""The analysis app: runs in, tables, statistics, figures, report and dashboard logs out.

Every result is computed and every figure rendered before the first output file is written, so a bad
input stops the job with one clear message and never leaves half a set of outputs.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import yaml

from selfexp import continual_world, dashboard, interrupt
from selfexp.analysis import figures as F
from selfexp.analysis import importers, transfer
from selfexp.analysis import robustness as R
from selfexp.analysis.comparison import compare_conditions, table_rows, terminal_summary
from selfexp.analysis.config import STATE_POOLS, AnalysisConfig, VariantConfig, validate
from selfexp.analysis.discovery import ANALYSIS_MARKER, CONTINUAL, CONTROL, RunInfo, discover, resolve_runs
from selfexp.analysis.errors import AnalysisError
from selfexp.analysis.pipeline import (
    ALL_LAYERS,
    Structure,
    checkpoint_rows,
    compute_structure,
    display_orders,
    labels_for_tau,
    transition_rows,
)
from selfexp.analysis.report import FigureEntry, build_report, html_table, verdict_list
from selfexp.analysis.summary import delta_statistics, tau_summary_rows
from selfexp.analysis.tables import csv_bytes, jsonable
from selfexp.analysis.timing import StageTimer
from selfexp.io import DiskFull, atomic_write_bytes, atomic_write_json
from selfexp.robot_kinds import ROBOT_KINDS

STATS_FILE = "stats.json"
CHECKPOINT_TABLE = "checkpoints.csv"
TRANSITION_TABLE = "transitions.csv"
TAU_TABLE = "tau_summary.csv"
REPORT_FILE = "report.html"
FIGURES_DIR = "figures"
STATS_SCHEMA = "selfexp-analysis/1"

CAPTIONS = {
    "comparison_cycles": "Continual and every control together: self persistence, task persistence and self size "
    "across cycles per hidden layer (paper Fig. 4 with the S2 baselines), and Δ = C_task − C_self by the source cycle "
    "of its transition; line = median across runs of each run's per-cycle mean, band = IQR across runs.",
    "comparison_delta": "Δ = C_task - C_self per condition: one dot per run (its mean over post-stabilisation "
    "transitions), square = mean of the runs with its confidence interval; runs are the independent units.",
    "fig2_alluvial": "Matched neuron families between successive policies, grouped by source and target subnetwork; "
    "purple = self, band width = number of families, opacity = mean persistence (paper Fig. 2).",
    "fig3_coactivation": "Reordered |co-activation| of one checkpoint per condition with block boundaries (white = "
    "self), over per-neuron persistence in the same order (paper Fig. 3).",
    "fig4_cycles": "Mean persistence (top) and subnetwork sizes (bottom) across cycles: median and IQR over runs and "
    "behaviours per cycle, dashed = mean over post-stabilisation cycles (paper Fig. 4).",
    "fig5_change": "Mean percent change 100(1 - p) per subnetwork and source cycle at behaviour switches, per layer "
    "and across layers (paper Fig. 5).",
    "overlay": "Pixel average of every post-stabilisation checkpoint's own reordered |R| (paper S5 overlay; each "
    "checkpoint is ordered by its own blocks, as in the authors' notebook).",
    "s1_tau_sizes": "Self and task subnetwork sizes against tau, mean and IQR over post-stabilisation checkpoints "
    "(paper S1).",
    "s2_tau_delta": "Mean separation Δ = C_task - C_self against tau with a 95% normal band (paper S2).",
}


@dataclass
class AnalysisResult:
    """What one analysis job produced: its folder, the statistics and the time per stage."""

    output_dir: Path
    stats: dict
    files: list[Path] = field(default_factory=list)
    timing: dict[str, float] = field(default_factory=dict)
    # per condition and layer: self size, persistence, Δ, then the verdicts (for the terminal)
    summary: str = ""


def scopes_of(structure: Structure) -> list[str]:
    """Per-layer scopes, plus the across-layer scope when more than one layer is analysed."""
    return list(structure.layer_names) + ([ALL_LAYERS] if len(structure.layers) > 1 else [])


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
                "seed": run.manifest.get("seed"),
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


FT_COLUMNS = ("run", "cycle", "task", "FT", "AUC", "AUC reference", "window (env steps)", "reference runs",
              "reason")  # fmt: skip


def forward_transfer_rows(forward: dict) -> list[dict]:
    """One report row per continual run, cycle and task, and the cycle's mean (one row where FT is not available)."""
    rows = []
    for label, ft in forward.items():
        if not ft["available"]:
            rows.append({"run": label, "reason": ft["reason"]})
            continue
        for c in ft["cycles"]:
            for task, r in c["tasks"].items():
                window = "{:g} to {:g}".format(*r["window"]) if r["window"] else ""
                rows.append(
                    {
                        "run": label,
                        "cycle": c["cycle"],
                        "task": task,
                        "FT": _or_nan(r["value"]),
                        "AUC": _or_nan(r["auc"]),
                        "AUC reference": _or_nan(r["reference_auc"]),
                        "window (env steps)": window,
                        "reference runs": r["references"],
                        "reason": r["reason"] or "",
                    }
                )
            rows.append(
                {"run": label, "cycle": c["cycle"], "task": "mean", "FT": _or_nan(c["mean_forward_transfer"])}
            )
    return rows


def _or_nan(v: float | None) -> float:
    """A value the report shows as a dash where it is None (not available)."""
    return math.nan if v is None else v


def _stats_rows(stats: dict) -> list[dict]:
    rows = []
    for cond, scopes in stats["conditions"].items():
        for scope, s in scopes.items():
            rows.append(
                {
                    "condition": cond,
                    "layer": scope,
                    "n": s["n"],
                    "C_self": s["change_self_mean"],
                    "C_task": s["change_task_mean"],
                    "mean Δ": s["mean"],
                    "sd": s["sd"],
                    "SE": s["se"],
                    "z": s["z"],
                    "log10 p": s["log10_p"],
                    f"z vs {s['benchmark']:g}": s["z_benchmark"],
                    f"log10 p vs {s['benchmark']:g}": s["log10_p_benchmark"],
                    f"LB {100 * s['confidence']:g}% (1-sided)": s["lower_bound_one_sided"],
                    "bootstrap low": s["bootstrap"]["low"],
                    "bootstrap high": s["bootstrap"]["high"],
                    "frac Δ>0": s["frac_positive"],
                }
            )
    return rows


def render_figures(
    structure: Structure,
    labels: dict,
    ckpt_rows: list[dict],
    trans_rows: list[dict],
    tau_rows: list[dict],
    comparison: dict,
    *,
    tau: float,
    min_source_cycle: int,
    sweep: bool,
) -> list[FigureEntry]:
    """Draw every figure of the job to PNG bytes (nothing is written yet); the comparison comes first."""
    orders = display_orders(structure, labels, tau)
    figs = {
        "comparison_cycles": F.fig_comparison(
            structure, ckpt_rows, trans_rows, comparison["conditions"], min_source_cycle
        ),
        "comparison_delta": F.fig_comparison_delta(comparison),
        "fig2_alluvial": F.fig_alluvial(structure, labels, min_source_cycle),
        "fig3_coactivation": F.fig_coactivation(structure, labels, orders, min_source_cycle),
        "fig4_cycles": F.fig_cycles(structure, ckpt_rows, min_source_cycle),
        "fig5_change": F.fig_change_heatmaps(structure, trans_rows),
        "overlay": F.fig_overlay(structure, labels, orders, min_source_cycle),
    }
    if sweep:
        figs["s1_tau_sizes"] = F.fig_tau_sizes(tau_rows)
        figs["s2_tau_delta"] = F.fig_tau_delta(tau_rows)
    return [
        FigureEntry(
            name,
            f"{CAPTIONS[name]} τ = {tau:g}." if not name.startswith("s") else CAPTIONS[name],
            F.to_png(fig),
        )
        for name, fig in figs.items()
    ]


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


def run_analysis(
    cfg: AnalysisConfig, output_dir: str | Path, variants: list[VariantConfig] | None = None
) -> AnalysisResult:
    """Analyse the configured runs and write tables, stats.json, figures and report.html to `output_dir`.

    `variants` are the variants the robustness table compares (the app passes every conf/variant/ preset);
    without them it compares the job's own variant only.
    """
    validate(cfg)
    out = Path(output_dir)
    timer = StageTimer()
    importers.check_settings(cfg)
    if cfg.states and cfg.state_pool != "all":
        raise AnalysisError(
            f"state_pool={cfg.state_pool} with states={cfg.states}: the file is the one pool; state_pool chooses "
            "among reference episodes (run directories, or imported checkpoints with rollout.env)"
        )
    imported = None
    pool_runs: list[RunInfo] = []
    if cfg.checkpoints:  # other people's checkpoints (selfexp.analysis.importers), read into the same RunInfo
        with timer.stage("discovery"):
            imported = importers.import_runs(cfg)
        runs = imported.runs
    else:
        with timer.stage("discovery"):
            paths = resolve_runs(list(cfg.runs), cfg.runs_root)
        if transfer.split_transfer_runs(paths):
            return run_transfer_analysis(cfg, paths, out, timer)
        with timer.stage("discovery"):
            runs = discover(list(cfg.runs), cfg.runs_root)
            pool_runs = discover(list(cfg.state_pool_runs), cfg.runs_root) if cfg.state_pool_runs else []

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

    structure = structure_for(cfg.state_pool)
    if cfg.min_source_cycle is None:
        cfg = replace(cfg, min_source_cycle=default_min_source_cycle(structure))
    scopes = scopes_of(structure)
    all_ckpt_rows: list[dict] = []
    all_trans_rows: list[dict] = []
    tau_rows: list[dict] = []
    by_tau: dict[str, dict] = {}
    main: dict = {}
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
            by_tau[f"{tau:g}"] = delta_statistics(
                t_rows,
                scopes=scopes,
                benchmark=cfg.benchmark,
                confidence=cfg.confidence,
                resamples=cfg.bootstrap_resamples,
                seed=cfg.seed,
            )
            tau_rows += tau_summary_rows(
                c_rows, t_rows, tau, scopes=scopes, min_source_cycle=cfg.min_source_cycle
            )
        all_ckpt_rows += c_rows
        all_trans_rows += t_rows
        if math.isclose(tau, cfg.tau):
            main = {"labels": labels, "ckpt_rows": c_rows, "trans_rows": t_rows, "stats": by_tau[f"{tau:g}"]}

    with timer.stage("statistics"):
        comparison = compare_conditions(
            runs,
            main["ckpt_rows"],
            main["trans_rows"],
            scopes=scopes,
            min_source_cycle=cfg.min_source_cycle,
            level=cfg.comparison_level,
        )
        forward = forward_transfer_of(runs)
    robust: list[dict] = []
    if cfg.robustness:
        with timer.stage("robustness"):
            robust = R.robustness_rows(
                runs,
                lambda pool: structure if pool == cfg.state_pool else structure_for(pool),
                pools=[cfg.state_pool] if cfg.states else robustness_pools(runs, pool_runs),
                variants=variants or [cfg.variant],
                taus=sorted({round(float(t), 6) for t in [*cfg.robustness_taus, cfg.tau]}),
                scopes=scopes,
                min_source_cycle=cfg.min_source_cycle,
                level=cfg.comparison_level,
            )
    with timer.stage("figures"):
        figures = render_figures(
            structure,
            main["labels"],
            main["ckpt_rows"],
            main["trans_rows"],
            tau_rows,
            comparison,
            tau=cfg.tau,
            min_source_cycle=cfg.min_source_cycle,
            sweep=len(cfg.taus) > 1,
        )

    run_rows = run_info_rows(runs, structure)
    stats = {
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
        "runs": run_rows,
        # imported checkpoints: each file's format, layout and sha256, and where the states came from
        **({"imported": imported.record} if imported else {}),
        "comparison": comparison,
        **({"forward_transfer": forward} if forward is not None else {}),
        "main": main["stats"],
        "by_tau": by_tau,
        "tau_summary": tau_rows,
        **({"robustness": {"rows": robust, "counts": R.verdict_counts(robust)}} if cfg.robustness else {}),
    }
    config_yaml = yaml.safe_dump(asdict(cfg), sort_keys=False)
    with timer.stage("report"):
        stats["timing_s"] = dict(timer.seconds)
        html_text = _report_html(
            cfg, stats, structure, runs, main, tau_rows, figures, config_yaml, timer, robust
        )

    interrupt.check()  # a Ctrl-C that arrived during the figures stops here, before anything is written
    with timer.stage("write"):
        tables = {CHECKPOINT_TABLE: all_ckpt_rows, TRANSITION_TABLE: all_trans_rows, TAU_TABLE: tau_rows}
        if cfg.robustness:
            tables[R.ROBUSTNESS_TABLE] = robust
        files = _write_outputs(out, stats, tables, figures, html_text)
    with timer.stage("dashboard"):
        _log_dashboard(cfg, out, stats, main, tau_rows, figures, timer)
    stats["timing_s"] = dict(timer.seconds)
    atomic_write_json(out / STATS_FILE, jsonable(stats))
    return AnalysisResult(
        output_dir=out,
        stats=stats,
        files=files,
        timing=dict(timer.seconds),
        summary="\n".join(
            [terminal_summary(comparison), *R.summary_lines(robust)]
            + [
                f"{label}: {line}"
                for label, ft in (forward or {}).items()
                for line in continual_world.forward_transfer_lines(ft)
            ]
        ),
    )


def run_transfer_analysis(
    cfg: AnalysisConfig, paths: list[Path], out: Path, timer: StageTimer
) -> AnalysisResult:
    """Transfer runs (manifest "transfer" block): pairs, paired statistics, figures and report (selfexp.analysis.transfer)."""
    job = transfer.analyse(cfg, paths, timer)
    interrupt.check()  # nothing is written before here
    with timer.stage("write"):
        try:
            mark_output_dir(out)
            files = dict(job.outputs)
            files |= {f"{FIGURES_DIR}/{f.name}.png": f.png for f in job.figures}
            files[REPORT_FILE] = job.report_html.encode()
            for name, data in files.items():
                atomic_write_bytes(out / name, data)
        except DiskFull:
            raise  # one line of its own (analysis.cli)
        except OSError as exc:
            raise AnalysisError(
                f"cannot write the analysis outputs to {out} ({exc.strerror or exc}); "
                "point hydra.run.dir (or runs_root) to a writable folder"
            ) from None
    with timer.stage("dashboard"):
        images = {f"figures/{f.name}": out / FIGURES_DIR / f"{f.name}.png" for f in job.figures}
        transfer.log_dashboard(cfg, out, job, timer, images)
    return AnalysisResult(
        output_dir=out,
        stats=job.results,
        files=[out / name for name in files],
        timing=dict(timer.seconds),
        summary="\n".join(job.verdicts),
    )


def _report_html(cfg, stats, structure, runs, main, tau_rows, figures, config_yaml, timer, robust) -> str:
    intro = [
        f"Robot {stats['robot']}; {len(runs)} run(s) "
        f"({sum(r.condition == CONTINUAL for r in runs)} continual, {sum(r.condition == CONTROL for r in runs)} control); "
        f"{len(structure.checkpoints)} successful checkpoints; layers {', '.join(structure.layer_names)}.",
        f"τ = {cfg.tau:g}; variant {cfg.variant.name}: subnetworks on the {cfg.variant.subnetwork_side} checkpoint of "
        f"each transition, {cfg.variant.checkpoint_matching.replace('_', '-')} matching for per-checkpoint persistence.",
        f"T = {structure.num_states} shared states sampled (seed {cfg.seed}) from {pool_text(structure)}; "
        f"statistics over transitions with source cycle ≥ {cfg.min_source_cycle}.",
    ]
    if "imported" in stats:
        intro.append(importers.report_line(stats["imported"]))
    if structure.sampled_with_replacement:
        intro.append(
            f"Note: the pool holds fewer states than T = {structure.num_states}, so states were drawn with replacement."
        )
    comparison = stats["comparison"]
    cond_rows, test_rows = table_rows(comparison)
    lead_figs = [f for f in figures if f.name.startswith("comparison_")]
    lead = [
        "<h2>Continual versus controls (runs are the independent units)</h2>",
        verdict_list(comparison["verdicts"]),
        *lead_figs,
        f"<p>Per condition: means over runs of each run's post-stabilisation values (cycle ≥ {cfg.min_source_cycle}); "
        f"Δ with a {100 * cfg.comparison_level:g}% t-interval over runs.</p>",
        html_table(list(cond_rows[0]), cond_rows) if cond_rows else "",
        "<p>Continual − control: Welch's t-test on run means (SciPy <code>ttest_ind(equal_var=False)</code>), "
        f"two-sided, with its {100 * cfg.comparison_level:g}% confidence interval.</p>",
        html_table(list(test_rows[0]), test_rows)
        if test_rows
        else "<p>No continual-control pair to test.</p>",
    ]
    if "forward_transfer" in stats:
        ft_rows = forward_transfer_rows(stats["forward_transfer"])
        lead += [
            "<h2>Continual World forward transfer</h2>",
            "<p>FT_i = (AUC_i − AUC_i^b) / (1 − AUC_i^b): the area under task i's success curve during its phase "
            "against the same task's curve in the single-task controls' first phase (trained from scratch), each "
            f"normalised by the common step window. Curve: {continual_world.SUCCESS_MEASURE}. Several control seeds: "
            f"{continual_world.REFERENCE_AVERAGE}.</p>",
            html_table(FT_COLUMNS, ft_rows)
            if ft_rows
            else "<p>No continual run to compute forward transfer for.</p>",
        ]
    if robust:
        lead += [
            "<h2>Robustness: the run-level verdicts under every state pool, variant and τ</h2>",
            "<p>Each row repeats the continual − control test above with one choice changed: the state pool "
            "(<code>all</code> analysed runs' reference episodes, each run its <code>own</code>, the "
            "<code>continual</code> runs' only as in the authors' notebooks), the variant (which checkpoint of a "
            "transition defines self and task) and τ. " + "; ".join(R.summary_lines(robust)) + ".</p>",
            html_table(list(robust[0]), robust, cfg.report_max_rows),
        ]
    ckpt_cols = list(main["ckpt_rows"][0]) if main["ckpt_rows"] else []
    trans_cols = list(main["trans_rows"][0]) if main["trans_rows"] else []
    sections = [
        ("Runs", html_table(list(stats["runs"][0]), stats["runs"])),
        (
            f"The paper's descriptive test (§S6): Δ over transitions at τ = {cfg.tau:g} (percentage points)",
            '<p class="note">These z-tests treat every transition as independent; the transitions of one run share '
            "its weights, so their p-values describe the runs analysed and are not evidence for a condition. "
            "The comparison above rests on run-level statistics.</p>"
            + html_table(list(_stats_rows(main["stats"])[0]), _stats_rows(main["stats"])),
        ),
    ]
    if len(cfg.taus) > 1:
        sections.append(("τ sensitivity", html_table(list(tau_rows[0]), tau_rows)))
    sections += [
        (
            f"Per-checkpoint table (τ = {cfg.tau:g})",
            html_table(ckpt_cols, main["ckpt_rows"], cfg.report_max_rows),
        ),
        (
            f"Per-transition table (τ = {cfg.tau:g})",
            html_table(trans_cols, main["trans_rows"], cfg.report_max_rows),
        ),
        ("Time per stage (s)", html_table(["stage", "seconds"], [[k, v] for k, v in timer.seconds.items()])),
    ]
    train_cfgs = "".join(
        f"<details><summary>{run.label}</summary><pre>{yaml.safe_dump(run.train_config, sort_keys=False)}</pre></details>"
        for run in runs
        if run.train_config
    )
    if train_cfgs:
        sections.append(("Training configs (saved by each run)", train_cfgs))
    return build_report(
        title=f"selfexp analysis: {stats['robot']}, τ = {cfg.tau:g}",
        intro=intro,
        sections=sections,
        figures=[f for f in figures if f not in lead_figs],
        config_yaml=config_yaml,
        lead=lead,
    )


def pool_text(structure: Structure) -> str:
    """Where the states came from, for the report's first lines."""
    n = len(structure.pool_runs)
    if not n:
        return f"a pool of {structure.pool_size} states given by the user"
    runs = ", ".join(structure.pool_runs) if n <= 6 else f"{n} runs"
    if structure.state_pool == "own":
        sizes = sorted(structure.pool_sizes.values())
        return f"each run's own reference episodes (pools of {sizes[0]} to {sizes[-1]} states)"
    return f"a pool of {structure.pool_size} states (state_pool={structure.state_pool}: {runs})"


def _write_outputs(out, stats, tables, figures, html_text) -> list[Path]:
    try:
        return _write_files(out, stats, tables, figures, html_text)
    except DiskFull:
        raise  # one line of its own (analysis.cli)
    except OSError as exc:
        raise AnalysisError(
            f"cannot write the analysis outputs to {out} ({exc.strerror or exc}); "
            "point hydra.run.dir (or runs_root) to a writable folder"
        ) from None


def _write_files(out, stats, tables, figures, html_text) -> list[Path]:
    mark_output_dir(out)
    files = []
    for name, data in [
        *[(name, csv_bytes(rows)) for name, rows in tables.items()],
        *[(f"{FIGURES_DIR}/{f.name}.png", f.png) for f in figures],
    ]:
        atomic_write_bytes(out / name, data)
        files.append(out / name)
    atomic_write_json(out / STATS_FILE, jsonable(stats))
    atomic_write_bytes(out / REPORT_FILE, html_text.encode())
    files += [out / STATS_FILE, out / REPORT_FILE]
    return files


def _log_dashboard(cfg, out, stats, main, tau_rows, figures, timer) -> None:
    logger = dashboard.make_logger(
        cfg.logger,
        exp_name=f"analysis__{stats['robot']}__tau{cfg.tau:g}__{out.name}",
        log_dir=out,
        group="analysis",
        tags=["analysis", cfg.variant.name, stats["robot"]],
        config=jsonable(asdict(cfg)),
        job_type="analysis",
    )
    try:
        for k, tau in enumerate(stats["taus"]):
            metrics = {"tau_sweep/tau": tau}
            for r in (r for r in tau_rows if r["tau"] == tau):
                prefix = f"tau_sweep/{r['condition']}/{r['layer']}"
                for key in ("delta_mean", "self_size_mean", "task_size_mean"):
                    if math.isfinite(r[key]):
                        metrics[f"{prefix}/{key}"] = r[key]
            dashboard.log_metrics(logger, metrics, step=k)
        # the job's results are final values, not a series: W&B's run summary holds every one of them
        metrics = {f"time/{k}": v for k, v in timer.seconds.items()}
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
            for name, t in sc["tests"].items():
                for key in ("diff", "low", "high", "p"):
                    if math.isfinite(t[key]):
                        metrics[f"comparison/{scope}/{name.replace(' ', '')}/{key}"] = t[key]
        for label, ft in stats.get("forward_transfer", {}).items():
            for c in ft.get("cycles", []):
                values = {t: r["value"] for t, r in c["tasks"].items()} | {"mean": c["mean_forward_transfer"]}
                for task, v in values.items():
                    if v is not None:
                        metrics[f"forward_transfer/{label}/cycle{c['cycle']}/{task}"] = v
        dashboard.log_summary(logger, metrics)
        dashboard.log_images(
            logger, {f"figures/{f.name}": out / FIGURES_DIR / f"{f.name}.png" for f in figures}
        )
        srows = _stats_rows(main["stats"])
        if srows:
            dashboard.log_table(
                logger, "tables/delta_statistics", list(srows[0]), [list(r.values()) for r in srows]
            )
        cond_rows, test_rows = table_rows(stats["comparison"])
        dashboard.log_table(
            logger, "tables/verdicts", ["verdict"], [[v] for v in stats["comparison"]["verdicts"]]
        )
        for name, rows in (
            ("tables/comparison_conditions", cond_rows),
            ("tables/comparison_tests", test_rows),
            ("tables/checkpoints", main["ckpt_rows"]),
            ("tables/transitions", main["trans_rows"]),
        ):
            if rows:
                dashboard.log_table(
                    logger, name, list(rows[0]), [[jsonable(v) for v in r.values()] for r in rows]
                )
    finally:
        dashboard.finish(logger)


def mark_output_dir(output_dir: str | Path) -> None:
    """Tag a folder as analysis output so run discovery never treats it as a training run or sweep."""
    path = Path(output_dir)
    path.mkdir(parents=True, exist_ok=True)
    atomic_write_bytes(path / ANALYSIS_MARKER, b"selfexp analysis output\n")
