"""Sharing the machine: the demo's training loop alone, beside a second demo job, and beside another CPU-heavy
program, each with the training app's own choice of threads (default settings, no launcher).

    python benchmarks/sharing.py [--loop-steps 30720] [--out benchmarks/results/sharing.json]

Each job is `train_throughput.py`'s demo-settings loop (quadruped walk, 32 worlds, batch 256, the loss compiled)
in its own process. Target: beside one other CPU-heavy job a demo job runs no worse than the share of the cores
it gets, about 2x slower than alone on 2 cores.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
# another program that does not share: a float32 matrix product on every core torch finds, until killed
HOG = "import torch\nx = torch.randn(1024, 1024)\nwhile True:\n    x = torch.tanh(x @ x) \n"


def _job(args, *overrides: str) -> subprocess.Popen:
    cmd = [
        sys.executable,
        str(Path(__file__).resolve()),
        "--job",
        "--loop-steps",
        str(args.loop_steps),
        *overrides,
    ]
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True, cwd=HERE.parent)


def _result(proc: subprocess.Popen) -> dict:
    out, _ = proc.communicate()
    if proc.returncode != 0:
        raise SystemExit(f"a benchmark job failed (exit {proc.returncode})")
    return json.loads(out.strip().splitlines()[-1])


def scenario(args, name: str, jobs: list[list[str]], hog: bool = False) -> dict:
    """Start the jobs together (and the hog first, when asked), wait for all, and return their rates."""
    hog_proc = subprocess.Popen([sys.executable, "-c", HOG]) if hog else None
    try:
        if hog_proc is not None:
            time.sleep(3.0)  # the hog has its threads busy before the job looks at the cores
        t0 = time.perf_counter()
        procs = [_job(args, *o) for o in jobs]
        results = [_result(p) for p in procs]
        wall = time.perf_counter() - t0
    finally:
        if hog_proc is not None:
            hog_proc.kill()
            hog_proc.wait()
    return {"scenario": name, "hog": hog, "wall_s": wall, "jobs": results}


def run_one_job(loop_steps: int, overrides: list[str]) -> None:
    sys.path.insert(0, str(HERE))
    from train_throughput import selfexp_loop

    r = selfexp_loop(loop_steps, 4096, overrides, app_threads=True)
    print(json.dumps(r))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--loop-steps", type=int, default=30720)
    ap.add_argument("--out", default="benchmarks/results/sharing.json")
    ap.add_argument("--only", type=int, nargs="*", help="run only these scenarios (indices into the plan)")
    ap.add_argument("--job", action="store_true", help=argparse.SUPPRESS)
    args, overrides = ap.parse_known_args()
    if args.job:
        run_one_job(args.loop_steps, overrides)
        return
    fixed2, wide = ["profile.threads=2"], ["network.width=256"]
    plan = [
        ("alone", [[]], False),
        ("two demo jobs side by side", [[], []], False),
        ("beside a 2-thread matmul program", [[]], True),
        ("alone, 2 threads fixed (profile.threads=2)", [fixed2], False),
        ("two side by side, 2 threads fixed each", [fixed2, fixed2], False),
        # an update a second thread pays for: each job starts on both cores, then takes its share
        ("alone, 2 x 256 networks", [wide], False),
        ("two side by side, 2 x 256 networks", [wide, wide], False),
    ]
    if args.only:
        plan = [plan[i] for i in args.only]
    rows = []
    for name, jobs, hog in plan:
        print(f"{name} ...", flush=True)
        rows.append(scenario(args, name, jobs, hog))
    alone = {
        tuple(r["jobs"][0]["overrides"]): r["jobs"][0]["env_steps_per_s"]
        for r in rows
        if len(r["jobs"]) == 1 and not r["hog"]
    }
    print(f"\n{'scenario':<46} {'env-steps/s per job':>22} {'slowdown':>10}  threads (start -> end)")
    for r in rows:
        base = alone[tuple(r["jobs"][0]["overrides"])]
        rates = [j["env_steps_per_s"] for j in r["jobs"]]
        r["slowdown"] = [base / x for x in rates]
        threads = ", ".join(f"{j['threads_at_start']} -> {j['threads_at_end']}" for j in r["jobs"])
        print(
            f"{r['scenario']:<46} {' / '.join(f'{x:,.0f}' for x in rates):>22} "
            f"{' / '.join(f'{s:.2f}x' for s in r['slowdown']):>10}  {threads}"
        )
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    if args.only and out.is_file():  # a partial run replaces its own scenarios and keeps the others
        names = {r["scenario"] for r in rows}
        rows = [r for r in json.loads(out.read_text())["scenarios"] if r["scenario"] not in names] + rows
    out.write_text(json.dumps({"loop_steps": args.loop_steps, "scenarios": rows}, indent=2) + "\n")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
