"""Where a demo-profile run's time goes, stage by stage: the training app's own run (Experiment.run) of two
fixed-length demo phases (quadruped walk then wiggle) with the monitor on, every stage wrapped in a timer.

    python benchmarks/phase_breakdown.py [--steps 57344] [--behaviors walk wiggle] [--out ...]

Each stage's calls, wall time, share of the run's wall time and this process's main-thread CPU time (the figure
that survives another job's load on the machine), the compiles (the SAC loss's first call, TorchDynamo's graphs
and recompiles, the env's fused maths), garbage collection, and the targets: a phase's wall time within 1.3x of
its SAC updates' own time (compile excluded, stated apart). The learner's threads are the app's own choice.
"""

from __future__ import annotations

import argparse
import functools
import gc
import json
import os
import resource
import statistics
import tempfile
import time
from collections import defaultdict
from pathlib import Path

import torch

# stage -> [calls, wall s, main-thread CPU s, first call's wall s, longest call's wall s]; a stage nested in
# another is counted in both (see NESTED)
STAGES: dict[str, list[float]] = defaultdict(lambda: [0, 0.0, 0.0, 0.0, 0.0])
# stages that run inside another stage of the table (name -> the stage that contains it)
NESTED = {
    "env_compile": "(in the env builds)",
    "env_step": "collect",
    "env_reset": "collect",
    "loss_first_call": "update",
    "gc_gen0": "(anywhere)",
    "gc_gen1": "(anywhere)",
    "gc_gen2": "(anywhere)",
}
UPDATE_MS: list[float] = []


def add(name: str, wall: float, cpu: float) -> None:
    s = STAGES[name]
    s[3] = wall if s[0] == 0 else s[3]
    s[0] += 1
    s[1] += wall
    s[2] += cpu
    s[4] = max(s[4], wall)


def timed(name: str, fn):
    """`fn` with its calls' wall and main-thread CPU time added to STAGES[name]."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        t0, c0 = time.perf_counter(), time.thread_time()
        try:
            return fn(*args, **kwargs)
        finally:
            add(name, time.perf_counter() - t0, time.thread_time() - c0)

    return wrapper


def patch(obj, attr: str, name: str) -> None:
    setattr(obj, attr, timed(name, getattr(obj, attr)))


def instrument() -> None:
    """Wrap every stage of a run in a timer (the library's own functions, patched where they are looked up)."""
    from torchrl.collectors import Collector
    from torchrl.data import TensorDictReplayBuffer

    from selfexp import cores, monitor
    from selfexp.envs.batched import BatchedMujocoEnv
    from selfexp.training import callbacks, experiment, phase, plateau, sac

    patch(phase, "make_train_env", "train_env_build")
    patch(phase, "make_agent", "agent_build")
    patch(BatchedMujocoEnv, "_compiled_compute", "env_compile")
    patch(BatchedMujocoEnv, "_step", "env_step")
    patch(BatchedMujocoEnv, "_reset", "env_reset")
    patch(Collector, "update_policy_weights_", "policy_weights_sync")
    patch(TensorDictReplayBuffer, "extend", "replay_extend")
    patch(TensorDictReplayBuffer, "sample", "replay_sample")
    patch(phase.FinishedEpisodes, "add", "host_checks")
    patch(phase.FinishedEpisodes, "drain", "host_checks")
    patch(plateau.PlateauDetector, "add", "host_checks")
    patch(plateau.PlateauDetector, "stats", "host_checks")
    patch(sac.SACAgent, "raise_if_nonfinite", "host_checks")
    patch(cores.ThreadShare, "poll", "thread_share")
    patch(callbacks.ProgressLog, "on_log", "log_progress")
    patch(phase.PhaseTrainer, "train", "phase_attempt")
    patch(experiment.Experiment, "_random_returns", "random_baselines")
    patch(experiment.Experiment, "_reference", "reference_episode")
    patch(experiment.rundir, "write_checkpoint", "checkpoint_write")
    patch(experiment.rundir, "write_manifest", "manifest_write")
    patch(monitor.SelfMonitor, "after_phase", "monitor_submit")
    patch(monitor.SelfMonitor, "close", "monitor_wait")

    update = sac.SACAgent.update

    def timed_update(self, batch):
        first = self.updates == 0
        t0, c0 = time.perf_counter(), time.thread_time()
        out = update(self, batch)
        wall = time.perf_counter() - t0
        if first:
            add("loss_first_call", wall, time.thread_time() - c0)
        else:
            UPDATE_MS.append(1e3 * wall)
        return out

    sac.SACAgent.update = timed("update", timed_update)

    # the collector's batches: the loop's `next(batches)`
    next_batch = Collector.iterator

    def iterator(self):
        it = next_batch(self)
        while True:
            with_timer = timed("collect", lambda: next(it))
            try:
                yield with_timer()
            except StopIteration:
                return

    Collector.iterator = iterator

    gc_start: list[float] = []

    def on_gc(phase_: str, info: dict) -> None:
        if phase_ == "start":
            gc_start[:] = [time.perf_counter(), time.thread_time()]
        elif gc_start:
            add(
                f"gc_gen{info['generation']}",
                time.perf_counter() - gc_start[0],
                time.thread_time() - gc_start[1],
            )

    gc.callbacks.append(on_gc)


def load() -> dict:
    """The machine's load: 1-minute load average and how busy the CPUs were over 1 s (all processes)."""
    from selfexp import cores

    free = cores.free_cores(1.0)
    return {"loadavg_1min": os.getloadavg()[0], "cpus": os.cpu_count(), "cores_busy_by_others": None
            if free is None else (os.cpu_count() or 1) - free}  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--steps", type=int, default=57344, help="env steps per phase (the demo's plateau.max_steps)"
    )
    ap.add_argument("--behaviors", nargs="+", default=["walk", "wiggle"])
    ap.add_argument("--override", action="append", default=[], metavar="KEY=VALUE")
    ap.add_argument("--out", default="benchmarks/results/phase_breakdown.json")
    args = ap.parse_args()

    from hydra import compose, initialize_config_dir
    from omegaconf import OmegaConf

    from selfexp.config import register_configs
    from selfexp.training.experiment import experiment_for

    instrument()
    register_configs()
    conf = Path(__file__).resolve().parents[1] / "conf"
    behaviors = "[" + ",".join(args.behaviors) + "]"
    overrides = ["profile=demo", "logger=none", "monitor.self=true", "profile.cycles=1",
                 # one attempt a phase, carried on whatever its return (so the monitor has its pair)
                 "plateau.max_retries=0", "plateau.on_fail=accept",
                 f"curriculum.behaviors={behaviors}", f"plateau.min_steps={args.steps}",
                 f"plateau.max_steps={args.steps}", *args.override]  # fmt: skip
    with initialize_config_dir(str(conf), version_base="1.3"):
        tc = OmegaConf.to_object(compose("train", overrides=overrides))
    before = load()
    said: list[str] = []
    r0 = resource.getrusage(resource.RUSAGE_SELF)
    t0, c0 = time.perf_counter(), time.process_time()
    with tempfile.TemporaryDirectory(prefix="phase_breakdown_") as tmp:
        init = timed("runner_init (probe env)", experiment_for)
        runner = init(tc, Path(tmp) / "run", echo=said.append)
        manifest = runner.run()
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        r1 = resource.getrusage(resource.RUSAGE_SELF)
        children = resource.getrusage(resource.RUSAGE_CHILDREN)
        from selfexp.monitor import read_records

        monitor_s = [rec["seconds"] for rec in read_records(runner.run_dir)]
    after = load()
    counters = {k: dict(v) for k, v in torch._dynamo.utils.counters.items()}
    phases = [{"behavior": ph["behavior"], "env_steps": ph["env_steps"]} for ph in manifest["phases"]]
    n_updates = len(UPDATE_MS)
    sorted_ms = sorted(UPDATE_MS)
    median_ms = statistics.median(UPDATE_MS) if UPDATE_MS else float("nan")
    # updates after the first that took 20x the median: a recompile (or a stall of the machine)
    slow = [ms for ms in UPDATE_MS if ms > 20 * median_ms]
    rows = []
    for name, (calls, w, c, first, longest) in sorted(STAGES.items(), key=lambda kv: -kv[1][1]):
        rows.append({"stage": name, "calls": int(calls), "wall_s": w, "share_of_run": w / wall, "cpu_s": c,
                     "first_call_s": first, "longest_call_s": longest, "inside": NESTED.get(name, "")})  # fmt: skip
    attempt = STAGES["phase_attempt"][1]
    upd = STAGES["update"][1] - STAGES["loss_first_call"][1]
    result = {
        "what": f"{len(args.behaviors)} demo phases ({', '.join(args.behaviors)}), {args.steps} env steps each",
        "cpu_model": _cpu_model(),
        "torch": torch.__version__,
        "learner_threads": torch.get_num_threads(),
        "said": [s for s in said if s.startswith("selfexp:") and "monitor" not in s],
        "load_before": before,
        "load_after": after,
        "run_wall_s": wall,
        "run_cpu_s_this_process": cpu,
        "rusage_self": {
            "user_s": r1.ru_utime - r0.ru_utime,
            "sys_s": r1.ru_stime - r0.ru_stime,
            "voluntary_switches": r1.ru_nvcsw - r0.ru_nvcsw,
            "involuntary_switches": r1.ru_nivcsw - r0.ru_nivcsw,
        },  # fmt: skip
        "rusage_children_cpu_s": children.ru_utime + children.ru_stime,
        "monitor_analysis_s": monitor_s,
        "stages": rows,
        "updates": n_updates + STAGES["loss_first_call"][0],
        "update_ms_median": median_ms,
        "update_ms_p99": sorted_ms[int(0.99 * (len(sorted_ms) - 1))] if sorted_ms else None,
        "updates_over_20x_median": len(slow),
        "updates_over_20x_median_s": sum(slow) / 1e3,
        "dynamo_counters": counters,
        "phases": phases,
        # the target: a phase's wall time (its attempts, the loss's compile left out) over its updates' own time
        "phase_wall_over_updates": (attempt - STAGES["loss_first_call"][1]) / max(upd, 1e-9),
        "phase_wall_over_updates_at_median": (attempt - STAGES["loss_first_call"][1])
        / max(median_ms * n_updates / 1e3, 1e-9),
    }
    print(f"\n{result['what']}; CPU {result['cpu_model']}, {result['learner_threads']} learner thread(s)")
    print(f"load: before {before}, after {after}")
    print(
        f"\n{'stage':<26} {'calls':>7} {'wall s':>8} {'% run':>6} {'CPU s':>8} {'first s':>8} {'max s':>7}  inside"
    )
    for r in rows:
        print(f"{r['stage']:<26} {r['calls']:>7} {r['wall_s']:>8.2f} {100 * r['share_of_run']:>5.1f}% "
              f"{r['cpu_s']:>8.2f} {r['first_call_s']:>8.2f} {r['longest_call_s']:>7.2f}  {r['inside']}")  # fmt: skip
    print(
        f"{'whole run':<26} {'':>7} {wall:>8.2f} {100:>5.1f}% {cpu:>8.2f}  (CPU: all threads of this process)"
    )
    print(f"\nmonitor worker CPU {result['rusage_children_cpu_s']:.1f} s, its analyses {monitor_s} s")
    print(f"updates {result['updates']}: median {median_ms:.2f} ms, p99 {result['update_ms_p99']:.2f} ms, "
          f"{len(slow)} over 20x the median ({result['updates_over_20x_median_s']:.1f} s)")  # fmt: skip
    print(f"TorchDynamo: {counters.get('stats', {})}; recompiles {counters.get('recompiles', {})}")
    print(f"phase attempts' wall (loss compile excluded) / their updates' time: {result['phase_wall_over_updates']:.2f}"
          f" (target 1.3); at the median update time: {result['phase_wall_over_updates_at_median']:.2f}")  # fmt: skip
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=2) + "\n")
    print(f"wrote {out}")


def _cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return "unknown"


if __name__ == "__main__":
    main()
