"""Throughput of the full analysis on a synthetic 50-cycle run, with the time per stage.

    python benchmarks/analysis_throughput.py [--cycles 50] [--width 150] [--num-states 50000] [--out DIR]

Writes a synthetic run (150 checkpoints, two 150-unit hidden layers, 1,000 reference states each), then
runs the whole analysis app on it (T = 50,000 states, the paper's 12-value tau sweep, every figure and the
report; dashboard off) and prints a Markdown table of seconds per stage. Target: <= 2 minutes on 2 cores.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import tempfile
import time
from pathlib import Path

import torch

from selfexp.analysis import AnalysisConfig, run_analysis
from selfexp.analysis.synthetic import SyntheticSpec, write_synthetic_run
from selfexp.dashboard import LoggerConfig

PAPER_TAUS = [0.5, 0.55, 0.6, 0.65, 0.7, 0.75, 0.8, 0.85, 0.9, 0.95, 0.99, 1.0]


def main() -> None:
    """Generate the run, analyse it once, print and save the stage table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cycles", type=int, default=50)
    ap.add_argument("--width", type=int, default=150)
    ap.add_argument("--num-states", type=int, default=50_000)
    ap.add_argument("--states-per-checkpoint", type=int, default=1000)
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--out", default="benchmarks/results", help="where the JSON result is written")
    args = ap.parse_args()

    work = Path(tempfile.mkdtemp(prefix="selfexp-analysis-bench-"))
    try:
        t0 = time.perf_counter()
        run = write_synthetic_run(
            work / "runs" / "bench",
            SyntheticSpec(
                cycles=args.cycles,
                width=args.width,
                self_sizes=(args.width * 2 // 5, args.width // 5),
                self_growth_cycles=min(15, args.cycles),
                states_per_checkpoint=args.states_per_checkpoint,
                shuffle_units=True,
                seed=0,
            ),
        )
        generate_s = time.perf_counter() - t0
        cfg = AnalysisConfig(
            runs=[str(run)],
            tau=0.7,
            tau_sweep=PAPER_TAUS,
            num_states=args.num_states,
            device=args.device,
            logger=LoggerConfig(backend="none"),
            progress=False,
        )
        t0 = time.perf_counter()
        result = run_analysis(cfg, work / "analysis")
        total_s = time.perf_counter() - t0
        n_ckpt = result.stats["runs"][0]["checkpoints"]
    finally:
        shutil.rmtree(work, ignore_errors=True)

    rows = sorted(result.timing.items(), key=lambda kv: -kv[1])
    print(
        f"\n{n_ckpt} checkpoints, 2 x {args.width} units, T = {args.num_states}, {len(PAPER_TAUS)} tau values"
    )
    print(
        f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, torch {torch.__version__}, "
        f"{torch.get_num_threads()} threads, device {args.device}\n"
    )
    print("| stage | seconds |\n|---|---:|")
    for name, sec in rows:
        print(f"| {name} | {sec:.2f} |")
    print(f"| **total (analysis)** | **{total_s:.2f}** |")
    print(f"\n(synthetic run written in {generate_s:.1f} s, not counted)")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "analysis_throughput.json").write_text(
        json.dumps(
            {
                "args": vars(args),
                "checkpoints": n_ckpt,
                "total_s": total_s,
                "generate_s": generate_s,
                "stages_s": result.timing,
            },
            indent=2,
        )
        + "\n"
    )


if __name__ == "__main__":
    main()
