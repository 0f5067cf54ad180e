"""The tau-independent structure of a set of runs: shared states, traces, co-activation and matching.

Activations, z-scores, co-activation matrices and the Hungarian matching do not depend on tau (only module
membership does), so they are computed once per checkpoint, layer and neighbouring pair, and every tau of
a sweep reuses them (selfexp.subnet.rows builds each tau's tables). Only a sliding window of three checkpoints' T-long traces is kept in memory.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import torch
from tqdm import tqdm

from selfexp import interrupt, memory, rundir
from selfexp.memory import Need
from selfexp.subnet.activations import layer_activations, layer_state, load_policy
from selfexp.subnet.errors import AnalysisError
from selfexp.subnet.matching import PairMatch, combine_neighbours, match_layers
from selfexp.subnet.runs import CONTINUAL, CONTROL, RunInfo
from selfexp.subnet.settings import STATE_POOLS, resolve_layers
from selfexp.subnet.states import pool_states, sample_states
from selfexp.timing import StageTimer


@dataclass
class LayerRecord:
    """What the tau-dependent steps need of one checkpoint's layer once its traces are dropped."""

    width: int
    alive: np.ndarray
    coact: np.ndarray
    persistence: np.ndarray | None = None  # per alive unit, NaN where never matched


@dataclass
class CheckpointRecord:
    """One analysed checkpoint: its run, its place in the run, and per-layer records."""

    run: int
    position: int
    ckpt: rundir.Checkpoint
    layers: dict[int, LayerRecord] = field(default_factory=dict)


@dataclass
class Structure:
    """Everything tau-independent: checkpoints, matched pairs, per-unit persistence and the transitions."""

    runs: list[RunInfo]
    layers: list[int]
    layer_names: list[str]
    checkpoints: list[CheckpointRecord]
    pairs: dict[tuple[int, int, int], PairMatch]
    transitions: list[tuple[int, int]]
    pool_size: int
    num_states: int
    sampled_with_replacement: bool
    # where the states came from (STATE_POOLS), the runs whose reference episodes formed the pool(s), and each
    # analysed run's pool size (they differ only with `own`)
    state_pool: str = "all"
    pool_runs: list[str] = field(default_factory=list)
    pool_sizes: dict[str, int] = field(default_factory=dict)

    def condition(self, ck: int) -> str:
        return self.runs[self.checkpoints[ck].run].condition


def needed_pairs(n: int, two_neighbour: bool) -> list[tuple[int, int]]:
    """Positions (source, target) within a run to match: every neighbour, plus t+-2 at the ends when asked."""
    pairs = [(i, i + 1) for i in range(n - 1)]
    if two_neighbour and n >= 3:
        pairs += sorted({(0, 2), (n - 3, n - 1)})
    return pairs


def pairings_of(pos: int, n: int, two_neighbour: bool) -> list[tuple[tuple[int, int], str]]:
    """The pairs that score one checkpoint's units, and which side of each pair it is on."""
    if not two_neighbour:
        return [((pos - 1, pos), "target")] if pos > 0 else [((0, 1), "source")]
    if n == 2:
        return [((0, 1), "source")] if pos == 0 else [((0, 1), "target")]
    if pos == 0:
        return [((0, 1), "source"), ((0, 2), "source")]
    if pos == n - 1:
        return [((n - 2, n - 1), "target"), ((n - 3, n - 1), "target")]
    return [((pos - 1, pos), "target"), ((pos, pos + 1), "source")]


def counted_transitions(run: RunInfo, require_behavior_change: bool) -> list[tuple[int, int]]:
    """Neighbouring positions that form transitions: behaviour changes in continual runs, every pair in controls."""
    ck = run.checkpoints
    keep_all = run.condition == CONTROL or not require_behavior_change
    return [(i, i + 1) for i in range(len(ck) - 1) if keep_all or ck[i].behavior != ck[i + 1].behavior]


def pool_sources(
    runs: Sequence[RunInfo], state_pool: str, named: Sequence[RunInfo] = ()
) -> list[list[RunInfo]]:
    """Per analysed run, the runs whose reference episodes form the pool its states are drawn from."""
    if state_pool not in STATE_POOLS:
        raise AnalysisError(f"state_pool={state_pool!r} is not one of {', '.join(STATE_POOLS)}")
    if state_pool == "own":
        return [[r] for r in runs]
    if state_pool == "all":
        return [list(runs)] * len(runs)
    if state_pool == "continual":
        source = [r for r in runs if r.condition == CONTINUAL]
        if not source:
            raise AnalysisError(
                "state_pool=continual: the analysed runs hold no continual run to pool reference states from "
                "(choose state_pool=all or own, or name the runs: state_pool=named state_pool_runs=[...])"
            )
        return [source] * len(runs)
    if not named:
        raise AnalysisError("state_pool=named: name the runs to pool from in state_pool_runs=[...]")
    return [list(named)] * len(runs)


def structure_bytes(num_states: int, obs_dim: int, width: int, depth: int, layers: int) -> tuple[int, int]:
    """compute_structure's peak memory, (host, device): the T sampled states (float32) and their indices (int64)
    on the host; on the analysis device the states again, one checkpoint's activations of every hidden layer and
    the analysed layers' T-long traces (float32) of the three checkpoints its window keeps."""
    host = num_states * (8 + 4 * obs_dim)
    return host, num_states * 4 * (obs_dim + width * (depth + 3 * layers))


def _device_for(runs: list[RunInfo], n_layers: int, num_states: int, state_pool: str, from_episodes: bool,
                device: str) -> torch.device:  # fmt: skip
    """The analysis device, once the shared states and their traces are known to fit (else one line)."""
    manifest0 = runs[0].manifest
    host, traces = structure_bytes(
        num_states,
        int(manifest0.robot["obs_dim"]),
        int(manifest0.network["width"]),
        int(manifest0.network["depth"]),
        n_layers,
    )
    if state_pool == "own" and from_episodes:  # one state set per run on the host
        host *= len(runs)
    key = f"num_states={num_states}"
    too_big = memory.cannot_fit(
        [Need(key, "the shared states", host), Need(key, "the shared states' traces", traces, str(device))]
    )
    if too_big:
        raise AnalysisError(too_big)
    try:
        dev = torch.device(device)
        torch.empty(0, device=dev)
    except (RuntimeError, AssertionError) as exc:
        raise AnalysisError(f"device={device!r} is not usable here ({str(exc).splitlines()[0]})") from None
    return dev


@dataclass
class _DrawnStates:
    """Each run's T states on the device, and where they came from."""

    per_run: list[torch.Tensor]
    pool_sizes: dict[str, int]
    replaced: bool
    pool_labels: list[str]


def _draw_states(runs: list[RunInfo], num_states: int, seed: int, dev: torch.device, state_pool: str,
                 pool_runs: Sequence[RunInfo], user_states: np.ndarray | None) -> _DrawnStates:  # fmt: skip
    """T states per run, drawn once per distinct pool with `seed` (user_states: the one pool)."""
    obs_dim = int(runs[0].manifest.robot["obs_dim"])
    if user_states is not None:
        sources, keys = [[] for _ in runs], [("states",)] * len(runs)
        states_np, replaced_here = sample_states(user_states, num_states, seed)
        drawn = {keys[0]: (torch.from_numpy(states_np).to(dev), int(user_states.shape[0]), replaced_here)}
    else:
        sources = pool_sources(runs, state_pool, pool_runs)
        keys = [tuple(str(r.path) for r in source) for source in sources]
        drawn = {}
    for key, source in zip(keys, sources, strict=True):
        if key not in drawn:
            pool = pool_states([c for r in source for c in r.checkpoints], obs_dim=obs_dim)
            states_np, replaced_here = sample_states(pool, num_states, seed)
            drawn[key] = (torch.from_numpy(states_np).to(dev), int(pool.shape[0]), replaced_here)
    return _DrawnStates(
        per_run=[drawn[key][0] for key in keys],
        pool_sizes={run.label: drawn[key][1] for run, key in zip(runs, keys, strict=True)},
        replaced=any(v[2] for v in drawn.values()),
        pool_labels=sorted({r.label for src in sources for r in src}),
    )


def _match_run(r_i: int, run: RunInfo, states: torch.Tensor, layer_idx: list[int], min_std: float,
               two_neighbour: bool, dev: torch.device, timer: StageTimer, records: list[CheckpointRecord],
               pairs: dict[tuple[int, int, int], PairMatch], bar: tqdm) -> None:  # fmt: skip
    """One run's checkpoint records and matched pairs, appended to `records` and `pairs`, with persistence."""
    base = len(records)
    n = len(run.checkpoints)
    wanted = needed_pairs(n, two_neighbour)
    window: dict[int, dict] = {}
    for pos, ck in enumerate(run.checkpoints):
        interrupt.check()  # a Ctrl-C stops between checkpoints (see selfexp.interrupt)
        with timer.stage("activations"):
            net = load_policy(ck, run.manifest).to(dev)
            acts = layer_activations(net, states, layer_idx)
        rec = CheckpointRecord(run=r_i, position=pos, ckpt=ck)
        window[pos] = {}
        with timer.stage("zscore_coactivation"):
            for i in layer_idx:
                st = layer_state(acts[i], min_std, f"{ck.path} layer hidden_{i}")
                window[pos][i] = st
                rec.layers[i] = LayerRecord(width=st.width, alive=st.alive, coact=st.coact)
        del acts
        records.append(rec)
        with timer.stage("matching"):
            for s, t in wanted:
                if t == pos:
                    for i in layer_idx:
                        pairs[(base + s, base + t, i)] = match_layers(window[s][i], window[t][i])
        # the traces of a checkpoint are needed until the pairs reaching two positions ahead are matched
        for old in [p for p in window if p < pos - 2]:
            del window[old]
        bar.update(1)
    with timer.stage("matching"):
        for pos in range(n):
            for i in layer_idx:
                scored = [
                    (pairs[(base + s, base + t, i)], side)
                    for (s, t), side in pairings_of(pos, n, two_neighbour)
                ]
                rec_layer = records[base + pos].layers[i]
                rec_layer.persistence = combine_neighbours(scored, rec_layer.alive.size)
    window.clear()


def compute_structure(
    runs: Sequence[RunInfo],
    *,
    layers: Sequence[int] | None,
    num_states: int,
    seed: int,
    min_std: float,
    two_neighbour: bool,
    require_behavior_change: bool,
    device: str = "cpu",
    timer: StageTimer | None = None,
    progress: bool = False,
    state_pool: str = "all",
    pool_runs: Sequence[RunInfo] = (),
    user_states: np.ndarray | None = None,
) -> Structure:
    """Shared states, per-layer traces, co-activation and matching for every run (tau-independent).

    Every run whose pool is the same is evaluated on the same T states (drawn once from that pool with `seed`),
    so `all`, `continual` and `named` give one state set for the whole job and `own` one per run. `user_states`
    given by the user (imported checkpoints with states=FILE, selfexp.analysis.importers) are the one pool instead
    of the reference episodes.
    """
    timer = timer or StageTimer()
    runs = list(runs)
    layer_idx = resolve_layers(layers, int(runs[0].manifest.network["depth"]))
    dev = _device_for(runs, len(layer_idx), num_states, state_pool, user_states is None, device)
    with timer.stage("states"):
        drawn = _draw_states(runs, num_states, seed, dev, state_pool, pool_runs, user_states)
    records: list[CheckpointRecord] = []
    pairs: dict[tuple[int, int, int], PairMatch] = {}
    transitions: list[tuple[int, int]] = []
    total = sum(len(r.checkpoints) for r in runs)
    bar = tqdm(total=total, desc="checkpoints", unit="ckpt", disable=not progress, leave=False)
    for r_i, run in enumerate(runs):
        base = len(records)
        _match_run(
            r_i, run, drawn.per_run[r_i], layer_idx, min_std, two_neighbour, dev, timer, records, pairs, bar
        )
        transitions += [(base + s, base + t) for s, t in counted_transitions(run, require_behavior_change)]
    bar.close()
    return Structure(
        runs=runs,
        layers=layer_idx,
        layer_names=[f"hidden_{i}" for i in layer_idx],
        checkpoints=records,
        pairs=pairs,
        transitions=transitions,
        pool_size=max(drawn.pool_sizes.values()),
        num_states=int(num_states),
        sampled_with_replacement=drawn.replaced,
        state_pool=state_pool,
        pool_runs=drawn.pool_labels,
        pool_sizes=drawn.pool_sizes,
    )
