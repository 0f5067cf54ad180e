"""The subnetwork analysis's figures and report.html: the paper's figures with their captions, the report's
lead (continual against the controls, forward transfer, robustness) and its tables."""

from __future__ import annotations

import math

import yaml

from selfexp import continual_world
from selfexp.analysis import importers
from selfexp.analysis import robustness as R
from selfexp.analysis.comparison import table_rows
from selfexp.analysis.figures.conditions import fig_comparison, fig_comparison_delta
from selfexp.analysis.figures.cycles import fig_change_heatmaps, fig_cycles
from selfexp.analysis.figures.style import to_png
from selfexp.analysis.figures.subnetworks import fig_alluvial, fig_coactivation, fig_overlay
from selfexp.analysis.figures.tau import fig_tau_delta, fig_tau_sizes
from selfexp.analysis.report import FigureEntry, build_report, html_table, verdict_list
from selfexp.subnet.rows import display_orders
from selfexp.subnet.runs import CONTINUAL, CONTROL
from selfexp.subnet.structure import Structure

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


def stats_rows(stats: dict) -> list[dict]:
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
        "comparison_cycles": fig_comparison(
            structure, ckpt_rows, trans_rows, comparison["conditions"], min_source_cycle
        ),
        "comparison_delta": fig_comparison_delta(comparison),
        "fig2_alluvial": fig_alluvial(structure, labels, min_source_cycle),
        "fig3_coactivation": fig_coactivation(structure, labels, orders, min_source_cycle),
        "fig4_cycles": fig_cycles(structure, ckpt_rows, min_source_cycle),
        "fig5_change": fig_change_heatmaps(structure, trans_rows),
        "overlay": fig_overlay(structure, labels, orders, min_source_cycle),
    }
    if sweep:
        figs["s1_tau_sizes"] = fig_tau_sizes(tau_rows)
        figs["s2_tau_delta"] = fig_tau_delta(tau_rows)
    return [
        FigureEntry(
            name,
            f"{CAPTIONS[name]} τ = {tau:g}." if not name.startswith("s") else CAPTIONS[name],
            to_png(fig),
        )
        for name, fig in figs.items()
    ]


def report_html(cfg, stats, structure, runs, main, tau_rows, figures, config_yaml, timer, robust) -> str:
    """The job's report.html: the comparison first, then the §S6 tests, the tables and the configs."""
    lead_figs = [f for f in figures if f.name.startswith("comparison_")]
    return build_report(
        title=f"selfexp analysis: {stats['robot']}, τ = {cfg.tau:g}",
        intro=_intro(cfg, stats, structure, runs),
        sections=_sections(cfg, stats, runs, main, tau_rows, timer),
        figures=[f for f in figures if f not in lead_figs],
        config_yaml=config_yaml,
        lead=_lead(cfg, stats, lead_figs, robust),
    )


def _intro(cfg, stats, structure, runs) -> list[str]:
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
    return intro


def _lead(cfg, stats, lead_figs, robust) -> list[str]:
    comparison = stats["comparison"]
    cond_rows, test_rows = table_rows(comparison)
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
    return lead


def _sections(cfg, stats, runs, main, tau_rows, timer) -> list[tuple[str, str]]:
    ckpt_cols = list(main["ckpt_rows"][0]) if main["ckpt_rows"] else []
    trans_cols = list(main["trans_rows"][0]) if main["trans_rows"] else []
    sections = [
        ("Runs", html_table(list(stats["runs"][0]), stats["runs"])),
        (
            f"The paper's descriptive test (§S6): Δ over transitions at τ = {cfg.tau:g} (percentage points)",
            '<p class="note">These z-tests treat every transition as independent; the transitions of one run share '
            "its weights, so their p-values describe the runs analysed and are not evidence for a condition. "
            "The comparison above rests on run-level statistics.</p>"
            + html_table(list(stats_rows(main["stats"])[0]), stats_rows(main["stats"])),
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
    return sections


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
