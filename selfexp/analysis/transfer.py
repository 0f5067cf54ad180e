"""Transfer runs (freeze / lesion interventions) in the analysis app: read, pair, measure, test, report.

A transfer run's manifest has a "transfer" block (intervention, family, seed, source_run, budget_env_steps) and
each phase is one transfer whose meta.json names its source checkpoint, source cycle, source behaviour and
target (docs/interventions.md). Two transfers form a pair when they share (source run, source cycle, source
behaviour, target, seed) and differ in the intervention of one comparison below. Everything is computed in
memory; selfexp.analysis.transfer_job turns it into the analysis job (figures, report, dashboard values).
"""

from __future__ import annotations

import logging
import math
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from selfexp import rundir, runlock
from selfexp.analysis import interventions as I
from selfexp.analysis.config import AnalysisConfig
from selfexp.families import COMPARISONS
from selfexp.io import read_json
from selfexp.subnet.errors import AnalysisError

RESULTS_FILE = "interventions.json"
PAIRS_FILE = "pairs.csv"
UNPAIRED_FILE = "unpaired.csv"
RESULTS_SCHEMA = "selfexp-interventions/1"
METRICS = {
    "horizontal_advantage": "horizontal advantage",
    "area_between": "area between curves",
    "steps_advantage": "steps advantage",
}
POOLED = "pooled"
log = logging.getLogger(__name__)


@dataclass
class Transfer:
    """One transfer (one phase of a transfer run): its pairing key and learning curve."""

    run: Path
    phase: str
    intervention: str
    family: str
    seed: int
    source_run: str
    source_checkpoint: str
    source_cycle: int
    source_behavior: str
    target: str
    budget: int
    status: str
    env_seed: int | None
    steps: np.ndarray
    returns: np.ndarray

    @property
    def key(self) -> tuple:
        return (self.source_run, self.source_cycle, self.source_behavior, self.target, self.seed)

    @property
    def transition(self) -> str:
        return f"{self.source_behavior}→{self.target}"

    @property
    def label(self) -> str:
        return f"{self.run.parent.name}/{self.run.name}/{Path(self.phase).name}"


def transfer_record(path: Path) -> rundir.TransferRecord | None:
    """The manifest's typed `transfer` block of a run directory, or None for a training run."""
    try:
        return rundir.read_run(path).transfer
    except rundir.RunDirError as exc:
        raise AnalysisError(f"{path}: unreadable run directory ({exc})") from None


def transfer_block(path: Path) -> dict | None:
    """The `transfer` block as plain data (the tables' columns), or None for a training run."""
    record = transfer_record(path)
    return None if record is None else record.to_dict()


def split_transfer_runs(paths: list[Path]) -> bool:
    """True when every run is a transfer run, False when none is; a mixed set is refused in one line."""
    kinds = {p: transfer_block(p) is not None for p in paths}
    if all(kinds.values()):
        return True
    if any(kinds.values()):
        t = next(p for p, k in kinds.items() if k)
        o = next(p for p, k in kinds.items() if not k)
        raise AnalysisError(
            f"runs= mixes transfer runs ({t}) and training runs ({o}); analyse the transfer sweep on its own"
        )
    return False


def load_transfers(path: Path) -> list[Transfer]:
    """Every finished transfer of one transfer run (the kept attempt of each phase; failed phases included)."""
    writer = runlock.active_writer(path)
    if writer:
        log.warning(f"{path} is still being written ({writer}); analysing what is finished so far")
    manifest = rundir.read_run(path)
    block = manifest.transfer
    out = []
    for phase in manifest.phases:
        rel = phase.last_checkpoint
        if rel is None:
            continue
        meta_path = path / rel / rundir.META_FILE
        try:
            meta = rundir.TransferMeta.from_dict(read_json(meta_path), f"{meta_path}:")
        except (OSError, ValueError) as exc:  # RunDirError is a ValueError: a missing or mistyped key
            raise AnalysisError(f"{meta_path}: unreadable transfer metadata ({exc})") from None
        if meta.intervention != block.intervention:
            raise AnalysisError(
                f"{meta_path}: intervention {meta.intervention!r} differs from the manifest's {block.intervention!r}"
            )
        if not meta.return_history:
            log.warning(f"{meta_path}: empty return_history; this transfer is left out")
            continue
        h = np.asarray(meta.return_history, dtype=float)
        if h.ndim != 2 or h.shape[1] != 2:
            raise AnalysisError(f"{meta_path}: return_history should be [[env_steps, return], ...]")
        out.append(
            Transfer(
                run=path,
                phase=rel,
                intervention=block.intervention,
                family=block.family,
                seed=block.seed,
                source_run=block.source_run,
                source_checkpoint=meta.source_checkpoint or "",
                source_cycle=meta.source_cycle,
                source_behavior=meta.source_behavior,
                target=meta.target,
                budget=block.budget_env_steps,
                status=phase.status,
                env_seed=meta.seed,
                steps=h[:, 0],
                returns=h[:, 1],
            )
        )
    return out


def pair_up(transfers: list[Transfer]) -> tuple[list[tuple[str, Transfer, Transfer]], list[dict]]:
    """Matched pairs (comparison, primary, reference) and one row per transfer that could not be paired."""
    unpaired: list[dict] = []
    index: dict[tuple, Transfer] = {}
    for t in sorted(transfers, key=lambda t: (str(t.run), t.phase)):
        k = (t.family, t.intervention, t.key)
        if k in index:
            unpaired.append(_unpaired_row(t, "", f"duplicate of {index[k].label} (same condition and key)"))
            continue
        index[k] = t
    used: set[int] = set()
    pairs = []
    active: defaultdict[tuple[str, str], list[str]] = defaultdict(list)
    for family, primary, reference in COMPARISONS:
        name = f"{primary}_vs_{reference}"
        side = {
            c: {k[2]: t for k, t in index.items() if k[0] == family and k[1] == c}
            for c in (primary, reference)
        }
        active[(family, primary)].append(reference)
        active[(family, reference)].append(primary)
        if not side[primary] or not side[reference]:
            continue
        for c, other in ((primary, reference), (reference, primary)):
            for key, t in side[c].items():
                if key not in side[other]:
                    unpaired.append(
                        _unpaired_row(
                            t, name, f"no {other} transfer with the same source checkpoint, target and seed"
                        )
                    )
        for key in sorted(set(side[primary]) & set(side[reference]), key=str):
            a, b = side[primary][key], side[reference][key]
            if a.budget != b.budget:
                reason = f"budgets differ ({a.budget} vs {b.budget} env steps)"
                unpaired += [_unpaired_row(a, name, reason), _unpaired_row(b, name, reason)]
                continue
            pairs.append((name, a, b))
            used |= {id(a), id(b)}
    for t in index.values():
        if id(t) not in used and not any(r["phase"] == t.phase and r["run"] == str(t.run) for r in unpaired):
            partners = active.get((t.family, t.intervention))
            why = (
                f"no {' or '.join(partners)} transfer runs in family {t.family}"
                if partners
                else f"no comparison uses intervention {t.intervention!r} in family {t.family!r}"
            )
            unpaired.append(_unpaired_row(t, "", why))
    return pairs, unpaired


def _unpaired_row(t: Transfer, comparison: str, reason: str) -> dict:
    return {
        "comparison": comparison,
        "intervention": t.intervention,
        "family": t.family,
        "transition": t.transition,
        "source_cycle": t.source_cycle,
        "seed": t.seed,
        "source_run": t.source_run,
        "reason": reason,
        "run": str(t.run),
        "phase": t.phase,
    }


class SourceReference:
    """Per pair, the return the target behaviour reached in the source run and its random-action return."""

    def __init__(self, runs_root: Path) -> None:
        self.runs_root = runs_root
        self._cache: dict[str, tuple[list[rundir.Checkpoint], dict] | None] = {}

    def _source(self, source_run: str, near: Path):
        if source_run not in self._cache:
            found = None
            for cand in (Path(source_run), self.runs_root / source_run, near / source_run):
                if rundir.is_run_dir(cand):
                    try:
                        found = (rundir.checkpoints(cand), rundir.read_manifest(cand))
                    except (rundir.RunDirError, ValueError, OSError):
                        found = None
                    break
            self._cache[source_run] = found
        return self._cache[source_run]

    def get(self, t: Transfer) -> tuple[float, float] | None:
        """(reference, baseline) from the source run: the last phase on the target behaviour at or before the
        source checkpoint (else the first after it); None when the source run or those numbers are missing."""
        src = self._source(t.source_run, t.run)
        if src is None:
            return None
        ckpts, manifest = src
        on_target = [c for c in ckpts if c.behavior == t.target]
        here = next((c for c in ckpts if str(c.path.relative_to(c.run)) == t.source_checkpoint), None)
        if not on_target:
            return None
        before = [c for c in on_target if here is None or c.index <= here.index]
        pick = before[-1] if before else on_target[0]
        ref = pick.meta.get("final_return")
        base = pick.meta.get("random_return", (manifest.get("random_returns") or {}).get(t.target))
        if not all(isinstance(v, int | float) and math.isfinite(v) for v in (ref, base)) or ref <= base:
            return None
        return float(ref), float(base)


def window_of(t: Transfer, window: list[float]) -> tuple[float, float]:
    return window[0] * t.budget, window[1] * t.budget


def pair_rows(pairs, cfg: AnalysisConfig, sources: SourceReference) -> list[dict]:
    """One row per pair: the three metrics and what they were computed from."""
    tr = cfg.transfer
    rows = []
    for name, a, b in pairs:
        x_min, x_max = window_of(a, tr.window)
        ref = sources.get(a)
        if ref is not None:
            reference, baseline, ref_from = ref[0], ref[1], "source_run"
        else:  # no usable source numbers: the range both curves of the pair span over the window
            ys = np.concatenate(
                [np.interp(np.linspace(x_min, x_max, 201), t.steps, t.returns) for t in (a, b)]
            )
            reference, baseline, ref_from = float(ys.max()), float(ys.min()), "pair_range"
        scale = reference - baseline
        level = I.reach_level(reference, baseline, tr.fraction)
        hadv = I.horizontal_advantage(a.steps, a.returns, b.steps, b.returns, x_min, x_max, tr.tie)
        t_a = I.steps_to_level(a.steps, a.returns, level, x_max)
        t_b = I.steps_to_level(b.steps, b.returns, level, x_max)
        sadv = I.steps_advantage(t_a, t_b, x_max)
        nan = float("nan")
        rows.append(
            {
                "comparison": name,
                "family": a.family,
                "primary": a.intervention,
                "reference": b.intervention,
                "transition": a.transition,
                "source_cycle": a.source_cycle,
                "seed": a.seed,
                "budget": a.budget,
                "x_min": x_min,
                "x_max": x_max,
                "end_primary": float(np.interp(x_max, a.steps, a.returns)),
                "end_reference": float(np.interp(x_max, b.steps, b.returns)),
                "tie": hadv is None,
                "horizontal_advantage": nan if hadv is None else hadv,
                "area_between": I.area_between(a.steps, a.returns, b.steps, b.returns, x_min, x_max, scale)
                if scale > 0
                else nan,
                "reference_return": reference,
                "baseline_return": baseline,
                "reference_from": ref_from,
                "level": level,
                "steps_primary": nan if t_a is None else t_a,
                "steps_reference": nan if t_b is None else t_b,
                "steps_advantage": nan if sadv is None else sadv,
                "status_primary": a.status,
                "status_reference": b.status,
                "env_seed_match": a.env_seed == b.env_seed,
                "source_run": a.source_run,
                "primary_run": f"{a.run}/{a.phase}",
                "reference_run": f"{b.run}/{b.phase}",
            }
        )
    return rows


def comparison_statistics(rows: list[dict], cfg: AnalysisConfig) -> dict:
    """Per comparison and metric: the paired tests pooled and per transition, and the verdict sentences."""
    tr = cfg.transfer
    out: dict = {}
    for name in dict.fromkeys(r["comparison"] for r in rows):
        mine = [r for r in rows if r["comparison"] == name]
        primary, reference = mine[0]["primary"], mine[0]["reference"]
        scopes = {POOLED: mine} | {
            t: [r for r in mine if r["transition"] == t] for t in sorted({r["transition"] for r in mine})
        }
        metrics: dict = {}
        verdicts = []
        for metric, label in METRICS.items():
            metrics[metric] = {}
            for scope, rs in scopes.items():
                vals = [r[metric] for r in rs if math.isfinite(r[metric])]
                s = I.paired_statistics(
                    vals, seed=cfg.seed, resamples=tr.resamples, confidence=1 - 2 * tr.alpha
                )
                s["left_out"] = len(rs) - len(vals)
                metrics[metric][scope] = s
            pooled = metrics[metric][POOLED]
            verdicts.append(
                I.verdict(
                    pooled,
                    primary=primary,
                    reference=reference,
                    ties=pooled["left_out"],
                    alpha=tr.alpha,
                    metric=label,
                )  # fmt: skip
            )
        out[name] = {
            "family": mine[0]["family"],
            "primary": primary,
            "reference": reference,
            "pairs": len(mine),
            "ties": sum(r["tie"] for r in mine),
            "metrics": metrics,
            "verdicts": verdicts,
        }
    return out


def stats_table(stats: dict) -> list[dict]:
    """The statistics as flat rows: comparison, metric, scope, then the numbers."""
    rows = []
    for name, c in stats.items():
        for metric, scopes in c["metrics"].items():
            for scope, s in scopes.items():
                rows.append(
                    {
                        "comparison": name,
                        "metric": metric,
                        "scope": scope,
                        "n": s["n"],
                        "left out": s["left_out"],
                        "primary wins": s["n_positive"],
                        "reference wins": s["n_negative"],
                        "mean %": s["mean"],
                        "median %": s["median"],
                        "sd": s["sd"],
                        "CI low": s["ci_low"],
                        "CI high": s["ci_high"],
                        "Cohen dz": s["cohen_dz"],
                        "bootstrap P(mean>0)": s["bootstrap_share_positive"],
                        "Wilcoxon p": s["wilcoxon_p"],
                        "sign p": s["sign_p"],
                        "t": s["t"],
                        "t p": s["t_p"],
                    }
                )
    return rows
