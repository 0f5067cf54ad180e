"""The SAC loss's first call (TorchDynamo + AOTAutograd + inductor compile) in a fresh process, from an empty
compile cache and from a warm one.

    python benchmarks/compile_cache.py [--warm-runs 2] [--width 150] [--batch 256] [--out ...]

Each row is a child process that builds the demo's SAC agent (2 x `--width` ReLU, batch `--batch`, the
benchmark's 36 observations and 8 actions, inductor) and times its first update, which compiles the loss. `cold`
runs on a new empty cache folder (and temporary folder, where torch keeps its precompiled C++ headers), `warm` on
the same folders again (what every later process of a study finds), `warm, AOTAutograd cache off` on them with
only inductor's FX-graph cache (what each process paid before AOTAutograd's cache took the loss). Printed for
each: the first update's wall and CPU time (the child's process time over the call, all its threads), the
child's whole life (imports and agent build included, and the CPU of the compile workers it reaped), the load
average beside it, the caches' hits and misses, and the weights after the update (the same SHA-256 in every row:
a cache changes no number). On a shared machine compare the CPU times."""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from phase_breakdown import _cpu_model as cpu_model

ROOT = Path(__file__).resolve().parents[1]
OBS, ACT = 36, 8


def first_update(width: int, batch_size: int) -> dict:
    """In this (fresh) process: build the agent, time its first update, and say what the caches did."""
    import torch
    import torch._dynamo.utils as dynamo_utils
    from tensordict import TensorDict
    from torchrl.data import Bounded

    from selfexp.config import NetworkConfig, SACConfig
    from selfexp.training.sac import make_agent, network_spec

    g = torch.Generator().manual_seed(0)
    batch = TensorDict(
        {
            "observation": torch.randn(batch_size, OBS, generator=g),
            "action": torch.rand(batch_size, ACT, generator=g) * 2 - 1,
            ("next", "observation"): torch.randn(batch_size, OBS, generator=g),
            ("next", "reward"): torch.randn(batch_size, 1, generator=g),
            ("next", "done"): torch.zeros(batch_size, 1, dtype=torch.bool),
            ("next", "terminated"): torch.zeros(batch_size, 1, dtype=torch.bool),
            ("next", "truncated"): torch.zeros(batch_size, 1, dtype=torch.bool),
        },
        batch_size=[batch_size],
    )
    net = NetworkConfig(width=width)
    torch.manual_seed(1)
    sac = SACConfig(compile=True, compile_backend="inductor")
    agent = make_agent(
        net, sac, network_spec(net, OBS, ACT), Bounded(-1.0, 1.0, shape=(1, ACT)), torch.device("cpu")
    )
    torch.manual_seed(2)
    load = os.getloadavg()[0]
    wall, cpu = time.perf_counter(), time.process_time()
    agent.update(batch)
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    weights = torch.cat([p.detach().flatten() for p in agent.loss.parameters()])
    counters = dynamo_utils.counters
    return {
        "first_update_wall_s": wall,
        "first_update_cpu_s": cpu,
        "load_before": load,
        "load_after": os.getloadavg()[0],
        "aot_autograd": dict(counters["aot_autograd"]),
        "fxgraph": {k: v for k, v in counters["inductor"].items() if k.startswith("fxgraph_cache")},
        "weights_sha256": hashlib.sha256(weights.numpy().tobytes()).hexdigest(),
        # wall seconds of PyTorch's timed compile stages (TorchDynamo's whole compile, the backend's part of it, ...)
        "compile_stages_wall_s": {k: sum(v) for k, v in dynamo_utils.compilation_time_metrics.items()},
    }


def run_child(args, cache: Path, **env_extra: str) -> dict:
    """One fresh process's first update on `cache`; adds the child's whole CPU time (its reaped workers too).
    Its temporary folder is `cache`/tmp, where torch keeps its precompiled C++ headers whatever the cache folder."""
    (cache / "tmp").mkdir(exist_ok=True)
    env = {
        **os.environ,
        "TORCHINDUCTOR_CACHE_DIR": str(cache / "torchinductor"),
        "TMPDIR": str(cache / "tmp"),
    }
    env.update(env_extra)
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    cmd = [sys.executable, __file__, "--child", "--width", str(args.width), "--batch", str(args.batch)]
    wall = time.perf_counter()
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, text=True)
    out = proc.stdout.read()
    _, status, usage = os.wait4(proc.pid, 0)
    proc.returncode = os.waitstatus_to_exitcode(status)
    if proc.returncode != 0:
        raise SystemExit(f"the child process exited {proc.returncode}")
    row = json.loads(out.strip().splitlines()[-1])
    row["process_wall_s"] = time.perf_counter() - wall
    row["process_cpu_s"] = usage.ru_utime + usage.ru_stime
    return row


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--width", type=int, default=150)
    ap.add_argument("--batch", type=int, default=256)
    ap.add_argument("--warm-runs", type=int, default=2, help="warm processes after the cold one (default 2)")
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "compile_cache.json"))
    args = ap.parse_args()
    if args.child:
        print(json.dumps(first_update(args.width, args.batch)))
        return
    rows = []
    with tempfile.TemporaryDirectory(prefix="selfexp-compile-cache-") as tmp:
        cache = Path(tmp)
        plan = [("cold", {})] + [("warm", {})] * args.warm_runs
        plan.append(("warm, AOTAutograd cache off", {"TORCHINDUCTOR_AUTOGRAD_CACHE": "0"}))
        for name, env in plan:
            row = {"run": name, **run_child(args, cache, **env)}
            rows.append(row)
            print(
                f"{name:<28} first update {row['first_update_wall_s']:6.1f} s wall {row['first_update_cpu_s']:6.1f} s"
                f" CPU | process {row['process_wall_s']:6.1f} s wall {row['process_cpu_s']:6.1f} s CPU"
                f" | load {row['load_before']:.1f}-{row['load_after']:.1f} | AOTAutograd {row['aot_autograd']}"
                f" FX graphs {row['fxgraph']} | weights {row['weights_sha256'][:12]}",
                flush=True,
            )
    same = len({r["weights_sha256"] for r in rows}) == 1
    print(f"CPU: {cpu_model()}, {os.cpu_count()} logical CPUs; the same weights in every row: {same}")
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    result = {"cpu_model": cpu_model(), "cpus": os.cpu_count(), "width": args.width, "batch": args.batch,
              "same_weights": same, "rows": rows}  # fmt: skip
    out.write_text(json.dumps(result, indent=2) + "\n")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
