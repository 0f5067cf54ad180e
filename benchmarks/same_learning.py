"""Whether a change to the training code left the demo's learning as it was: train the smoke profile and a short
demo-profile phase with the code of a source tree, fingerprint what the runs recorded, and compare two such
fingerprints.

    python benchmarks/same_learning.py record --tree . --out benchmarks/results/learning_new.json
    git archive <old> | tar -x -C /tmp/old && python benchmarks/same_learning.py record --tree /tmp/old --out old.json
    python benchmarks/same_learning.py compare old.json new.json

A fingerprint is the SHA-256 of every checkpoint's safetensors files (weights, reference episode) and every
value meta.json and the manifest record, less the clock's (wall time, dates). One learner thread (profile.threads=1)
and no dashboard, so the runs are reproducible on one machine however loaded it is.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import os
import subprocess
import sys
import tempfile
from pathlib import Path

# the runs: (name, overrides of launch/train.py)
RUNS = {
    "smoke": ["profile=smoke"],
    "demo_phase": [
        "profile=demo",
        "curriculum=walk_only",
        "profile.cycles=1",
        "plateau.min_steps=12288",
        "plateau.max_steps=12288",
        "profile.threads=1",
    ],
}
# what differs between two runs of the same code: the clock
CLOCK_KEYS = {"wall_time_s", "created", "started", "updated", "finished", "at"}


def _strip_clock(value):
    if isinstance(value, dict):
        return {k: _strip_clock(v) for k, v in value.items() if k not in CLOCK_KEYS}
    if isinstance(value, list):
        return [_strip_clock(v) for v in value]
    return value


def fingerprint(run_dir: Path) -> dict:
    """SHA-256 of each safetensors file and the clock-free JSON records of one run directory."""
    out: dict = {"files": {}, "records": {}}
    for path in sorted(run_dir.rglob("*")):
        rel = str(path.relative_to(run_dir))
        if path.suffix == ".safetensors":
            out["files"][rel] = hashlib.sha256(path.read_bytes()).hexdigest()
        elif path.name in ("meta.json", "manifest.json"):
            out["records"][rel] = _strip_clock(json.loads(path.read_text()))
    return out


def record(tree: Path, out: Path, runs: list[str]) -> None:
    env = {**os.environ, "PYTHONPATH": str(tree), "WANDB_MODE": "offline", "WANDB_SILENT": "true"}
    result = {"tree": str(tree), "runs": {}}
    with tempfile.TemporaryDirectory(prefix="same_learning_") as tmp:
        for name in runs:
            root = Path(tmp) / name
            cmd = [
                sys.executable,
                str(tree / "launch/train.py"),
                *RUNS[name],
                "logger=none",
                f"runs_root={root}",
            ]
            print("running:", " ".join(cmd[1:]), flush=True)
            subprocess.run(cmd, env=env, cwd=tree, check=True, stdout=subprocess.DEVNULL)
            (run_dir,) = {p.parent for p in root.rglob("manifest.json")}
            result["runs"][name] = fingerprint(run_dir)
            n = len(result["runs"][name]["files"])
            print(f"  {name}: {n} safetensors files fingerprinted", flush=True)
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
    a, b = json.loads(old.read_text()), json.loads(new.read_text())
    found: list[str] = []
    for name in sorted(set(a["runs"]) | set(b["runs"])):
        _diff(a["runs"].get(name), b["runs"].get(name), name, found)
    for line in found[:40]:
        print(line)
    files = sum(len(r["files"]) for r in a["runs"].values())
    print(
        f"{'identical' if not found else f'{len(found)} differences'}: {files} safetensors files and the "
        f"meta.json/manifest values of {', '.join(sorted(a['runs']))}"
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
