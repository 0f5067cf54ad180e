"""The one device command: the wheelhouse installed, versions and GPU, the CUDA tests, the throughput table and one
paper phase's estimate, each part's output under OUT, in under 8 minutes, going on past a part that fails.

    python benchmarks/gpu_check.py OUT [--wheelhouse wheelhouse] [--budget-s 480] [--tiny]

On the device machine (docs/gpu.md): `python3 benchmarks/gpu_check.py "$OUT"` with `wheelhouse` carried. Parts,
each a subprocess with its own time limit out of the budget, its output in OUT/<part>.txt:
  install     benchmarks/gpu_wheelhouse.py install WHEELHOUSE --target (a temporary folder) and its check
  versions    python, torch, jax, numpy, mujoco, torchrl; torch's GPU, jax's devices and nvidia-smi
  tests       the tests that need CUDA: the learner under torch's sync debug mode, MJX on the GPU against jax's CPU
  throughput  benchmarks/gpu_throughput.py (physics and env steps/s per backend at 1k-16k worlds, SAC updates/s
              at batch 32,768 from a device replay buffer, compiled, and one paper phase beside the authors'),
              its JSON in OUT/gpu_throughput.json
OUT/summary.json holds each part's exit code and time. `--tiny` runs the same parts at 64 worlds and batch 1024
with a 15-minute budget, to check the script on any machine (CPU included: the CUDA tests then skip).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CUDA_TESTS = (
    "tests/test_training.py::test_collect_replay_and_updates_never_synchronise_with_a_gpu",
    "tests/test_engine_mjx.py::test_mjx_on_a_gpu_steps_the_actions_torch_just_made_as_jax_on_the_cpu_does",
)
VERSIONS = """
import platform, sys
print("python", platform.python_version(), sys.executable)
for name in ("torch", "jax", "jaxlib", "numpy", "mujoco", "torchrl", "tensordict", "hydra"):
    try:
        m = __import__(name)
        print(name, getattr(m, "__version__", "?"), m.__file__)
    except Exception as e:
        print(name, "NOT IMPORTABLE:", type(e).__name__, e)
import torch
print("torch CUDA", torch.version.cuda, "available", torch.cuda.is_available())
for i in range(torch.cuda.device_count()):
    p = torch.cuda.get_device_properties(i)
    print(f"cuda:{i}", p.name, f"{p.total_memory / 2**30:.0f} GiB", f"{p.multi_processor_count} SMs")
import jax
print("jax devices", jax.devices())
import shutil, subprocess
smi = shutil.which("nvidia-smi")
print(subprocess.run([smi], capture_output=True, text=True).stdout if smi else "nvidia-smi: not on this machine")
"""


def run_part(name: str, cmd: list[str], out: Path, env: dict, limit_s: float) -> dict:
    """One part in a subprocess, stdout and stderr into OUT/<name>.txt; its exit code, or 'timeout'."""
    t0 = time.perf_counter()
    shown = " ".join("<script>" if "\n" in c else c for c in cmd)
    print(f"== {name} (at most {limit_s:.0f} s): {shown}", flush=True)
    with open(out / f"{name}.txt", "w") as log:
        # its own process group, so a part stopped at its limit takes its children (compile workers, the apps
        # a test starts) with it; the group is ended after every part
        proc = subprocess.Popen(
            cmd, cwd=ROOT, env=env, stdout=log, stderr=subprocess.STDOUT, start_new_session=True
        )
        try:
            rc: int | str = proc.wait(timeout=max(1.0, limit_s))
        except subprocess.TimeoutExpired:
            rc = "timeout"
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    wall = time.perf_counter() - t0
    tail = (out / f"{name}.txt").read_text(errors="replace").splitlines()[-25:]
    print("\n".join(tail), flush=True)
    print(f"== {name}: {'ok' if rc == 0 else f'FAILED ({rc})'} in {wall:.0f} s\n", flush=True)
    return {"part": name, "rc": rc, "wall_s": round(wall, 1)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", type=Path, help="folder for every part's output")
    ap.add_argument("--wheelhouse", type=Path, default=ROOT / "wheelhouse")
    ap.add_argument("--no-install", action="store_true", help="use the running environment as it is")
    ap.add_argument(
        "--budget-s", type=float, default=None, help="all parts together (default 480; --tiny 900)"
    )
    ap.add_argument(
        "--tiny", action="store_true", help="64 worlds, batch 1024: a check that the script works"
    )
    a = ap.parse_args()
    budget = a.budget_s or (900.0 if a.tiny else 480.0)
    deadline = time.perf_counter() + budget
    a.out.mkdir(parents=True, exist_ok=True)
    env = dict(os.environ, PYTHONUNBUFFERED="1", MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"))
    env.setdefault("WANDB_MODE", "offline")
    # jax's CUDA backend beside its CPU one in every part (a test process picks platforms once, at its first env)
    env.setdefault("JAX_PLATFORMS", "cuda,cpu" if _has_cuda() else "cpu")
    py = sys.executable
    parts = []
    site = Path(tempfile.mkdtemp(prefix="selfexp-site-")) / "site"
    if not a.no_install:
        parts.append(
            run_part(
                "install",
                [py, "benchmarks/gpu_wheelhouse.py", "install", str(a.wheelhouse), "--target", str(site)],
                a.out,
                env,
                0.25 * budget,
            )
        )
        env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(site), str(ROOT), env.get("PYTHONPATH")]))
    else:
        env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(ROOT), env.get("PYTHONPATH")]))
    parts.append(run_part("versions", [py, "-c", VERSIONS], a.out, env, 0.1 * budget))
    parts.append(
        run_part(
            "tests",
            [py, "-m", "pytest", "-q", "-rs", "-p", "no:cacheprovider", "-s", *CUDA_TESTS],
            a.out,
            env,
            max(30, 0.35 * (deadline - time.perf_counter())),
        )
    )
    left = deadline - time.perf_counter() - 10
    sizes = ["--tiny"] if a.tiny else ["--seconds", "1", "--repeats", "3"]
    parts.append(
        run_part(
            "throughput",
            [py, "benchmarks/gpu_throughput.py", *sizes, "--budget-s", f"{left:.0f}", "--out", str(a.out / "gpu_throughput.json")],
            a.out,
            env,
            max(30, left),
        )
    )  # fmt: skip
    shutil.rmtree(site.parent, ignore_errors=True)
    (a.out / "summary.json").write_text(json.dumps({"budget_s": budget, "parts": parts}, indent=2) + "\n")
    for p in parts:
        print(
            f"{p['part']:10} {'ok' if p['rc'] == 0 else 'FAILED (' + str(p['rc']) + ')':14} {p['wall_s']:6.0f} s"
        )
    sys.exit(0 if all(p["rc"] == 0 for p in parts) else 1)


def _has_cuda() -> bool:
    try:
        return subprocess.run(["nvidia-smi", "-L"], capture_output=True).returncode == 0
    except FileNotFoundError:
        return False


if __name__ == "__main__":
    main()
