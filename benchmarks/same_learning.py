"""Whether a change to the code left its behaviour as it was: train the smoke profile, a short demo-profile phase,
a freeze and a lesion transfer from the smoke run and the arm's smoke run, analyse the smoke run, all with the code
of one source tree; fingerprint what they recorded, and compare two such fingerprints.

    python benchmarks/same_learning.py record --tree . --out benchmarks/results/learning_new.json
    git archive <old> | tar -x -C /tmp/old && python benchmarks/same_learning.py record --tree /tmp/old --out old.json
    python benchmarks/same_learning.py compare old.json new.json

A fingerprint is the SHA-256 of every checkpoint's safetensors files (weights, reference episode) and every
value meta.json, intervention.json and the manifest record, less the clock's (wall time, dates) and the run's own
paths, and the analysis's stats.json less its clock. One learner thread (profile.threads=1) and no dashboard, so
the runs are reproducible on one machine however loaded it is (not across CPU models: record both fingerprints on
the same machine).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import os
import re
import subprocess
import sys
import tempfile
from pathlib import Path

# the jobs: name -> (app, arguments); {smoke} is the smoke run's directory (so the jobs after it depend on it)
TINY_TRANSFER = ["profile=smoke", "profile.transfer_steps=320", "intervention.num_states=2000"]
RUNS = {
    "smoke": ["launch/train.py", "profile=smoke"],
    "demo_phase": [
        "launch/train.py",
        "profile=demo",
        "curriculum=walk_only",
        "profile.cycles=1",
        "plateau.min_steps=12288",
        "plateau.max_steps=12288",
        "profile.threads=1",
    ],
    "freeze": ["launch/train.py", "-m", "+experiment=freeze", "source={smoke}", "seed=0", *TINY_TRANSFER],
    "lesion": [
        "launch/train.py",
        "-m",
        "+experiment=lesion",
        "source={smoke}",
        "seed=0",
        "transfer.min_source_cycle=1",
        "transfer.targets=[walk]",
        *TINY_TRANSFER,
    ],  # fmt: skip
    "arm_smoke": [
        "launch/train.py",
        "robot=sawyer",
        "profile=smoke",
        "profile.cycles=1",
        "plateau.max_steps=480",
    ],
    "analysis": ["analysis/run.py", "runs=[{smoke}]", "num_states=2000"],
}
# the jobs that need the smoke run
NEEDS_SMOKE = {name for name, args in RUNS.items() if any("{smoke}" in a for a in args)}
# what differs between two runs of the same code: the clock
CLOCK_KEYS = {
    "wall_time_s",
    "created",
    "started",
    "updated",
    "finished",
    "at",
    "seconds",
    "timings",
    "host",
    "timing_s",
}
RECORDS = ("meta.json", "manifest.json", "intervention.json", "stats.json")
# the temporary folder of one recording, as an absolute path or below a transfer sweep's folder
TMP = re.compile(r"/?tmp/same_learning_[^/]+")


def _normal(value):
    """A record without what differs between two recordings of the same code: the clock and the temp folder."""
    if isinstance(value, dict):
        return {TMP.sub("<root>", k): _normal(v) for k, v in value.items() if k not in CLOCK_KEYS}
    if isinstance(value, list):
        return [_normal(v) for v in value]
    if isinstance(value, str):
        return TMP.sub("<root>", value)
    return value


def fingerprint(out_root: Path) -> dict:
    """SHA-256 of each safetensors file and the clock-free JSON records under one job's output folder."""
    out: dict = {"files": {}, "records": {}}
    for path in sorted(out_root.rglob("*")):
        rel = str(path.relative_to(out_root))
        if path.suffix == ".safetensors":
            out["files"][rel] = hashlib.sha256(path.read_bytes()).hexdigest()
        elif path.name in RECORDS:
            out["records"][_dated(rel)] = json.loads(path.read_text())
    return _normal(out)


def _dated(rel: str) -> str:
    """An analysis folder is named by its start time: key it by what follows."""
    parts = Path(rel).parts
    return str(Path("analysis", *parts[2:])) if parts[:1] == ("analysis",) else rel


def record(tree: Path, out: Path, runs: list[str]) -> None:
    env = {**os.environ, "PYTHONPATH": str(tree), "WANDB_MODE": "offline", "WANDB_SILENT": "true"}
    if NEEDS_SMOKE & set(runs) and "smoke" not in runs:
        runs = ["smoke", *runs]
    result = {"tree": str(tree), "runs": {}}
    with tempfile.TemporaryDirectory(prefix="same_learning_") as tmp:
        smoke = ""
        for name in runs:
            root = Path(tmp) / name
            app, *args = RUNS[name]
            args = [a.replace("{smoke}", smoke) for a in args]
            cmd = [sys.executable, str(tree / app), *args, "logger=none", f"runs_root={root}"]
            print("running:", " ".join(cmd[1:]), flush=True)
            subprocess.run(cmd, env=env, cwd=tree, check=True, stdout=subprocess.DEVNULL)
            if name == "smoke":
                (run_dir,) = {p.parent for p in root.rglob("manifest.json")}
                smoke = str(run_dir)
            result["runs"][name] = fingerprint(root)
            n, m = len(result["runs"][name]["files"]), len(result["runs"][name]["records"])
            print(f"  {name}: {n} safetensors files and {m} records fingerprinted", flush=True)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=1) + "\n")
    print(f"wrote {out}")


def _diff(a, b, where: str, found: list[str]) -> None:
    if isinstance(a, dict) and isinstance(b, dict):
        for k in sorted(set(a) | set(b)):
            _diff(a.get(k, "<absent>"), b.get(k, "<absent>"), f"{where}/{k}", found)
    elif isinstance(a, list) and isinstance(b, list) and len(a) == len(b):
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            _diff(x, y, f"{where}[{i}]", found)
    elif a != b and not (isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b)):
        found.append(f"{where}: {a!r} != {b!r}")


def compare(old: Path, new: Path) -> int:
    a, b = (_normal(json.loads(p.read_text())) for p in (old, new))
    found: list[str] = []
    for name in sorted(set(a["runs"]) | set(b["runs"])):
        _diff(a["runs"].get(name), b["runs"].get(name), name, found)
    for line in found[:40]:
        print(line)
    files = sum(len(r["files"]) for r in a["runs"].values())
    print(
        f"{'identical' if not found else f'{len(found)} differences'}: {files} safetensors files and the "
        f"{'/'.join(RECORDS)} values of {', '.join(sorted(a['runs']))}"
    )
    return 1 if found else 0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("record", help="train the runs with a source tree's code and write their fingerprint")
    r.add_argument("--tree", type=Path, default=Path(__file__).resolve().parents[1])
    r.add_argument("--out", type=Path, required=True)
    r.add_argument("--runs", nargs="+", choices=sorted(RUNS), default=list(RUNS))
    c = sub.add_parser("compare", help="compare two fingerprints (exit status 1 where they differ)")
    c.add_argument("old", type=Path)
    c.add_argument("new", type=Path)
    args = ap.parse_args()
    if args.cmd == "record":
        record(args.tree.resolve(), args.out, args.runs)
    else:
        sys.exit(compare(args.old, args.new))


if __name__ == "__main__":
    main()
