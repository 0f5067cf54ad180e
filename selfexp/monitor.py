"""Watching a long run: after each finished phase, the new accepted checkpoint is analysed against the previous
one (self size, self and task persistence, Δ of that transition, per hidden layer) in a low-priority worker
process, and the numbers go to `<run>/monitor.jsonl` and the dashboard while training goes on.

The numbers are the analysis app's (selfexp.subnet.structure and .rows) for a run made of just that pair: the
shared states are sampled from the pair's two reference episodes, so `python analysis/run.py runs=[<run>]` on
a run holding exactly those two checkpoints, at the same tau, num_states and seed, gives the same numbers.
"""

from __future__ import annotations

import json
import logging
import math
import multiprocessing
import os
import signal
import threading
import time
from concurrent.futures import Future, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from contextlib import contextmanager
from dataclasses import asdict, dataclass
from pathlib import Path

from selfexp import dashboard, rundir
from selfexp.config import MonitorConfig, TrainConfig
from selfexp.io import DiskFull, append_line
from selfexp.subnet.settings import SELECTION_DEFAULTS
from selfexp.training.plan import RunCallback

MONITOR_FILE = "monitor.jsonl"
# the worker's nice level: the training loop keeps the cores; not SCHED_IDLE, which a run that keeps every core
# busy would starve, so a week-long run would show nothing until it ends
WORKER_NICE = 19
# what the dashboard and monitor.jsonl get of the checkpoint and transition tables, per layer
CHECKPOINT_KEYS = ("alive", "blocks", "self_size", "task_size", "self_persistence", "task_persistence")
TRANSITION_KEYS = ("change_self", "change_task", "delta")
log = logging.getLogger("selfexp.monitor")


@dataclass(frozen=True)
class PairSettings:
    """The analysis settings of one monitored pair, resolved from monitor.* and the selection's defaults."""

    tau: float
    num_states: int
    seed: int
    min_std: float
    subnetwork_side: str
    layers: list[int] | None


def settings_for(cfg: TrainConfig) -> PairSettings:
    """monitor.* with its nulls filled: the study's tau in a study, else the selection's (and analysis app's)
    defaults."""
    m, a = cfg.monitor, SELECTION_DEFAULTS
    tau = m.tau if m.tau is not None else (cfg.study.tau if cfg.study is not None else a.tau)
    return PairSettings(
        tau=float(tau),
        num_states=int(m.num_states if m.num_states is not None else a.num_states),
        seed=int(m.seed),
        min_std=float(a.min_std),
        subnetwork_side=m.subnetwork_side,
        layers=None if m.layers is None else list(m.layers),
    )


def enabled(cfg: TrainConfig) -> bool:
    """monitor.self, or (null) whether the run logs to a dashboard; never for transfer runs (no curriculum pairs)."""
    if cfg.source is not None:
        return False
    return bool(cfg.monitor.self) if cfg.monitor.self is not None else cfg.logger.backend != "none"


def analyse_pair(run_dir: str | os.PathLike, source: str, target: str, settings: PairSettings) -> dict:
    """The analysis app's tables for the run's checkpoints `source` -> `target` (folders under phases/)."""
    from selfexp.subnet.rows import ALL_LAYERS, checkpoint_rows, labels_for_tau, transition_rows
    from selfexp.subnet.runs import CONTINUAL, RunInfo, condition_of
    from selfexp.subnet.structure import compute_structure

    start = time.perf_counter()
    run = Path(run_dir)
    manifest = rundir.read_run(run)
    by_name = {c.name: c for c in rundir.checkpoints(run, status=rundir.CARRIED)}
    pair = [by_name[source], by_name[target]]
    info = RunInfo(
        path=run, manifest=manifest, train_config={}, condition=condition_of(manifest), checkpoints=pair
    )
    structure = compute_structure(
        [info],
        layers=settings.layers,
        num_states=settings.num_states,
        seed=settings.seed,
        min_std=settings.min_std,
        two_neighbour=False,  # a pair has no t+1 side: each checkpoint is scored by its match with the other
        require_behavior_change=False,  # always the pair's Δ; `counted` says whether the app's statistics use it
    )
    labels = labels_for_tau(structure, settings.tau)
    ck_rows = [r for r in checkpoint_rows(structure, labels, settings.tau) if r["checkpoint"] == target]
    tr_rows = transition_rows(
        structure, labels, settings.tau, side=settings.subnetwork_side, min_source_cycle=0
    )
    # sizes and persistence are the new (target) checkpoint's; Δ splits units by monitor.subnetwork_side's blocks
    layers: dict[str, dict] = {r["layer"]: {k: r[k] for k in CHECKPOINT_KEYS} for r in ck_rows}
    for r in tr_rows:
        if r["layer"] == ALL_LAYERS:
            hidden = [layers[r2["layer"]] for r2 in ck_rows]
            layers[ALL_LAYERS] = {k: sum(h[k] for h in hidden) for k in ("self_size", "task_size")}
        layers[r["layer"]].update({k: r[k] for k in TRANSITION_KEYS})
    src, tgt = pair
    return {
        "source": source,
        "target": target,
        "source_index": src.index,
        "target_index": tgt.index,
        "source_cycle": src.cycle,
        "target_cycle": tgt.cycle,
        "source_behavior": src.behavior,
        "target_behavior": tgt.behavior,
        # whether the analysis app counts this pair as a transition (continual runs: a behaviour change)
        "counted": info.condition != CONTINUAL or src.behavior != tgt.behavior,
        **asdict(settings),
        "pool_size": structure.pool_size,
        "layers": layers,
        "seconds": time.perf_counter() - start,
    }


def read_records(run_dir: str | os.PathLike) -> list[dict]:
    """The monitor's records of a run, oldest first (a torn last line from a killed run is skipped)."""
    path = Path(run_dir) / MONITOR_FILE
    if not path.is_file():
        return []
    out = []
    for line in path.read_text().splitlines():
        try:
            out.append(json.loads(line))
        except json.JSONDecodeError:
            continue
    return out


# Ctrl-C in a terminal and a cluster's preemption signal go to the whole process group: the training process
# handles them, and the worker finishes its analysis or is dropped with it
_PARENT_SIGNALS = (signal.SIGINT, signal.SIGUSR1, signal.SIGUSR2)


@contextmanager
def _signals_held_from_the_worker():
    """Start a worker with the parent's signals blocked: it inherits this thread's signal mask, and its initializer
    ignores them and unblocks them, so a Ctrl-C during its start-up never ends it. This process's handlers stay as
    they are, so a signal that arrives meanwhile still reaches them (another thread takes it, or this one when
    the mask is restored). Ignoring the signals here instead lost a Ctrl-C sent while the worker started."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    before = signal.pthread_sigmask(signal.SIG_BLOCK, _PARENT_SIGNALS)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, before)


def _worker_init() -> None:
    """Ignore the parent's signals (held since the worker started, and dropped now), lower the worker's priority and
    keep it to one thread, so the training loop keeps its cores."""
    import torch

    for sig in _PARENT_SIGNALS:
        signal.signal(sig, signal.SIG_IGN)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, _PARENT_SIGNALS)
    try:
        os.nice(WORKER_NICE)
    except OSError:
        pass
    torch.set_num_threads(1)


class SelfMonitor(RunCallback):
    """Queues every not yet analysed pair of neighbouring accepted checkpoints to one background worker; as the
    experiment's run callback, it starts with the pairs an earlier command left unanalysed (killed, or a full
    disk) and waits for the last analysis before the run is marked finished."""

    def __init__(self, cfg: TrainConfig, run_dir: str | os.PathLike, *, logger=None, echo=print):
        # off (monitor.self=false, or null without a dashboard): after_phase and close do nothing
        self.active = enabled(cfg)
        self.run_dir = Path(run_dir)
        self.settings = settings_for(cfg)
        self.logger = logger
        self.echo = echo
        self._pool: ProcessPoolExecutor | None = None
        self._futures: dict[tuple[str, str], Future] = {}
        self._done = {(r["source"], r["target"]) for r in read_records(self.run_dir)}
        self._lock = threading.Lock()
        self._dropping = False
        # a full disk met writing monitor.jsonl: raised in the training thread at the next phase or at close, so
        # the app ends in its one line; the pair stays unwritten, and the resume analyses it again
        self._disk_full: DiskFull | None = None

    def on_start(self, experiment, manifest: dict) -> None:
        """The run's logger, monitor.jsonl as it is now (under the run's lock), and the pairs left unanalysed."""
        self.logger = experiment.logger
        self._done = {(r["source"], r["target"]) for r in read_records(self.run_dir)}
        self.after_phase(manifest)

    def on_phases_done(self, manifest: dict) -> None:
        self.close(wait=True)

    def after_phase(self, manifest: dict) -> None:
        """Submit the pairs the finished phase completed (and any a killed run left unanalysed); raises only the
        DiskFull a write of monitor.jsonl met."""
        if not self.active:
            return
        if self._disk_full is not None:
            raise self._disk_full
        try:
            ckpts = rundir.checkpoints(self.run_dir, status=rundir.CARRIED)
            for src, tgt in zip(ckpts, ckpts[1:], strict=False):
                key = (src.name, tgt.name)
                if key in self._done or key in self._futures:
                    continue
                step = sum(int(ph["env_steps"]) for ph in manifest["phases"] if ph["index"] <= tgt.index)
                if self._pool is None:
                    ctx = multiprocessing.get_context("spawn")  # no forked copy of the learner's threads
                    self._pool = ProcessPoolExecutor(1, mp_context=ctx, initializer=_worker_init)
                with _signals_held_from_the_worker():  # the worker starts here, with them blocked
                    fut = self._pool.submit(analyse_pair, self.run_dir, src.name, tgt.name, self.settings)
                self._futures[key] = fut
                fut.add_done_callback(lambda f, key=key, step=step: self._finished(key, step, f))
        except Exception as exc:  # the monitor never stops training
            self._say_failed("the next pair", exc)

    def _finished(self, key: tuple[str, str], step: int, fut: Future) -> None:
        try:
            if fut.cancelled() or self._dropping:
                return
            exc = fut.exception()
            if exc is not None:
                if isinstance(exc, BrokenProcessPool):
                    self._pool = None  # the next phase starts a new worker
                self._say_failed(f"{key[0]} -> {key[1]}", exc)
                return
            record = fut.result()
            with self._lock:
                try:
                    append_line(self.run_dir / MONITOR_FILE, json.dumps(record))
                except DiskFull as exc:
                    self._disk_full = exc
                    return
                self._done.add(key)
            metrics = {"monitor/target_index": record["target_index"], "time/monitor_s": record["seconds"]}
            for layer, vals in record["layers"].items():
                metrics.update({f"monitor/{layer}/{k}": v for k, v in vals.items() if _finite(v)})
            dashboard.log_metrics(self.logger, metrics, step)
            self.echo(summary_line(record))
        except Exception as exc:
            self._say_failed(f"{key[0]} -> {key[1]}", exc)

    def _say_failed(self, what: str, exc: BaseException) -> None:
        msg = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        self.echo(f"selfexp: monitor: {what} not analysed ({msg}); training goes on")

    def close(self, wait: bool = True) -> None:
        """Wait for the queued analyses and stop the worker; wait=False (an error or Ctrl-C) stops it at once,
        and a resume analyses the pairs it dropped. wait=True raises the DiskFull a write of monitor.jsonl met."""
        if self._pool is not None and wait:
            if any(not f.done() for f in self._futures.values()):
                self.echo("selfexp: monitor: waiting for the last analysis")
            self._pool.shutdown(wait=True)
        elif self._pool is not None:
            self._dropping = True
            self.logger = None  # the run's dashboard is being closed
            # Python >= 3.14 has terminate_workers(); before it, the pool's own table of its processes
            procs = list(getattr(self._pool, "_processes", {}).values())
            self._pool.shutdown(wait=False, cancel_futures=True)
            for proc in procs:
                proc.terminate()
        self._pool = None
        if wait and self._disk_full is not None:
            raise self._disk_full


def _finite(v) -> bool:
    return isinstance(v, int | float) and math.isfinite(v)


def summary_line(record: dict) -> str:
    """One line per analysed pair: self size, persistence and Δ per layer."""
    parts = []
    for layer, v in record["layers"].items():
        size = f"self {v['self_size']}/{v['self_size'] + v['task_size']}"
        pers = (
            f", persistence self {v['self_persistence']:.3f} task {v['task_persistence']:.3f}"
            if "self_persistence" in v
            else ""
        )
        parts.append(f"{layer}: {size}{pers}, Δ {v.get('delta', math.nan):.2f}")
    return (
        f"selfexp: monitor: {record['source_behavior']} (phase {record['source_index']}) -> "
        f"{record['target_behavior']} (phase {record['target_index']}), tau {record['tau']:g}: "
        + "; ".join(parts)
        + f" ({record['seconds']:.1f} s)"
    )


__all__ = ["MONITOR_FILE", "MonitorConfig", "SelfMonitor", "analyse_pair", "enabled", "read_records"]
