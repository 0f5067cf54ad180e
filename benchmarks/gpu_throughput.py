"""The paper-scale path on one machine: physics and env steps/s of the batched env per backend and world count,
SAC updates/s at the paper's batch, and what they make of one `paper` phase, beside the authors' derived rates.

    python benchmarks/gpu_throughput.py [--device cuda] [--worlds 1024 4096 8192 16384] [--batch 32768]
        [--backends mujoco mjx] [--budget-s S] [--tiny] [--out benchmarks/results/gpu_throughput.json]

MuJoCo C always runs on the CPU (all its cores); MJX (the `gpu` extra, docs/gpu.md) and the learner run on
`--device`. The authors sustained at least ~104k env-steps/s with ~13 SAC updates/s of batch 32,768, one update per
vector step of 8,192 worlds (rl_games 1.6.1). Target on one H100: >= 5x their env-steps/s at their update ratio,
i.e. a 250M-step phase in under 10 minutes. On a CPU, run it with small sizes to check it works
(`--tiny`: 64 worlds, batch 1024): the figures then say nothing about a GPU. The JSON is written after every row;
a backend or size that fails is recorded and the rest goes on (exit code 1 at the end). The device check,
benchmarks/gpu_check.py, runs it after the wheelhouse and the CUDA tests.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from pathlib import Path

import torch

try:
    from backends import measure
except ImportError:  # imported as benchmarks.gpu_throughput
    from benchmarks.backends import measure

AUTHORS_ENV_STEPS_PER_S = 104_000
AUTHORS_UPDATES_PER_S = 13
PHASE_ENV_STEPS = 250_000_000
# with --budget-s: the share of it the env table may start rows in; the SAC updates' compile takes the rest
ENV_SHARE = 0.5


def _sync(device: torch.device) -> None:
    if device.type == "cuda":
        torch.cuda.synchronize(device)


def update_rate(device: torch.device, batch: int, seconds: float, repeats: int) -> dict:
    """SAC updates/s of the paper profile's agent (its network and SAC settings) on `device`, from a replay buffer
    in device memory filled with random quadruped-sized transitions."""
    from hydra import compose, initialize_config_dir
    from omegaconf import OmegaConf
    from tensordict import TensorDict
    from torchrl.data import Bounded

    from selfexp.config import register_configs
    from selfexp.robots import robot_model
    from selfexp.training.sac import make_agent, make_replay_buffer, network_spec

    register_configs()
    conf = Path(__file__).resolve().parents[1] / "conf"
    with initialize_config_dir(str(conf), version_base="1.3"):
        tc = OmegaConf.to_object(compose("train", overrides=["profile=paper", "logger=none"]))
    r = robot_model("quadruped")
    obs, act = r.obs_dim, r.action_dim
    agent = make_agent(
        tc.network, tc.sac, network_spec(tc.network, obs, act), Bounded(-1.0, 1.0, shape=(1, act)), device
    )
    n = 4 * batch
    rb = make_replay_buffer(n, batch, device)
    z = torch.zeros(n, 1, dtype=torch.bool, device=device)
    rb.extend(
        TensorDict(
            {
                "observation": torch.randn(n, obs, device=device),
                "action": torch.rand(n, act, device=device) * 2 - 1,
                ("next", "observation"): torch.randn(n, obs, device=device),
                ("next", "reward"): torch.randn(n, 1, device=device),
                ("next", "done"): z,
                ("next", "terminated"): z,
                ("next", "truncated"): z,
            },
            batch_size=[n],
        )
    )
    t0 = time.perf_counter()
    agent.update(rb.sample())  # the first update compiles (sac.compile)
    _sync(device)
    first_s = time.perf_counter() - t0
    rates = []
    for _ in range(repeats):
        k, t0 = 0, time.perf_counter()
        while time.perf_counter() - t0 < seconds:
            agent.update(rb.sample())
            k += 1
        _sync(device)
        rates.append(k / (time.perf_counter() - t0))
    return {"batch": batch, "first_update_s": first_s, "updates_per_s": statistics.median(rates)}


def phase_estimate(
    env_steps_per_s: float, updates_per_s: float, worlds: int, updates_per_vector_step: float
) -> dict:
    """One vector step of `worlds` env steps plus its updates, one after the other (the loop does not overlap them)."""
    per_vector_step_s = worlds / env_steps_per_s + updates_per_vector_step / updates_per_s
    rate = worlds / per_vector_step_s
    return {
        "updates_per_vector_step": updates_per_vector_step,
        "env_steps_per_s": rate,
        "x_authors": rate / AUTHORS_ENV_STEPS_PER_S,
        "phase_250M_min": PHASE_ENV_STEPS / rate / 60,
    }


def _estimates(rows: list[dict], upd: dict | None) -> list[dict]:
    """One paper phase per backend at its best measured world count, at the authors' update ratio and the paper's."""
    estimates = []
    for backend in dict.fromkeys(r["backend"] for r in rows if "env" in r):
        best = max((r for r in rows if r["backend"] == backend and "env" in r), key=lambda r: r["env"])
        # the env rows count physics steps; an env step (the authors' unit) is `substeps` of them
        env_rate = best["env"] / best["substeps"]
        row = {"backend": backend, "worlds": best["worlds"], "env_steps_per_s_alone": env_rate}
        if upd is None:  # the updates failed: the env rate alone
            estimates.append(row)
        for ups in (1.0, 32.0) if upd else ():
            estimates.append({**row, **phase_estimate(env_rate, upd["updates_per_s"], best["worlds"], ups)})
    return estimates


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--device", default="cuda" if torch.cuda.is_available() else "cpu")
    ap.add_argument("--robot", default="quadruped")
    ap.add_argument("--worlds", type=int, nargs="+", default=[1024, 4096, 8192, 16384])
    ap.add_argument("--backends", nargs="+", default=["mujoco", "mjx"])
    ap.add_argument("--batch", type=int, default=32768)
    ap.add_argument("--seconds", type=float, default=2.0)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument(
        "--budget-s",
        type=float,
        default=None,
        help=f"start no env row after {ENV_SHARE} of these seconds, so the SAC updates are measured too",
    )
    ap.add_argument(
        "--tiny", action="store_true", help="64 worlds, batch 1024, 0.5 s x 1: a check on any machine"
    )
    ap.add_argument("--out", default="benchmarks/results/gpu_throughput.json")
    a = ap.parse_args()
    if a.tiny:
        a.worlds, a.batch, a.seconds, a.repeats = [64], 1024, 0.5, 1
    t_start = time.perf_counter()
    device = torch.device(a.device)
    card = torch.cuda.get_device_name(device) if device.type == "cuda" else "CPU"
    print(f"{a.robot}, device {a.device} ({card}), torch threads {torch.get_num_threads()}", flush=True)
    out = Path(a.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    result = {"device": a.device, "card": card, "robot": a.robot, "env": [], "updates": None, "phase": []}

    def write() -> None:
        # after every part, so a run stopped at its time limit keeps what it measured
        result["phase"] = _estimates(result["env"], result["updates"])
        out.write_text(json.dumps(result, indent=2) + "\n")

    print(f"{'backend':8} {'worlds':>7} {'physics steps/s':>16} {'env steps/s':>12}  first step", flush=True)
    for n in a.worlds:
        for backend in a.backends:
            if a.budget_s and time.perf_counter() - t_start > ENV_SHARE * a.budget_s:
                print(
                    f"{backend:8} {n:>7}  skipped: past {ENV_SHARE} of the {a.budget_s:.0f} s budget",
                    flush=True,
                )
                result["env"].append({"backend": backend, "worlds": n, "skipped": "time budget"})
                continue
            where = "cpu" if backend == "mujoco" else a.device
            try:
                r = measure(backend, a.robot, n, where, a.seconds, a.repeats)
            except Exception as e:  # one failing backend or size leaves the rest of the table
                print(f"{backend:8} {n:>7}  FAILED: {type(e).__name__}: {e}", flush=True)
                result["env"].append({"backend": backend, "worlds": n, "error": f"{type(e).__name__}: {e}"})
                continue
            r["device"] = where
            result["env"].append(r)
            print(
                f"{backend:8} {n:>7} {r['physics']:>16,.0f} {r['env']:>12,.0f}  {r['first_step_s']:.1f} s",
                flush=True,
            )
            write()
    try:
        upd = update_rate(device, a.batch, a.seconds, a.repeats)
        result["updates"] = upd
        print(
            f"SAC updates/s at batch {a.batch} on {a.device}: {upd['updates_per_s']:,.1f} (first {upd['first_update_s']:.1f} s)"
        )
    except Exception as e:
        print(f"SAC updates at batch {a.batch} on {a.device}: FAILED: {type(e).__name__}: {e}", flush=True)
        result["updates"] = None
        result["updates_error"] = f"{type(e).__name__}: {e}"
    write()
    print(
        f"authors (derived): {AUTHORS_ENV_STEPS_PER_S:,} env-steps/s, {AUTHORS_UPDATES_PER_S} updates/s at batch 32,768"
    )
    print(
        f"\none paper phase ({PHASE_ENV_STEPS / 1e6:.0f}M env steps), env step then updates, per backend's best world count:"
    )
    for e in result["phase"]:
        if "env_steps_per_s" not in e:
            print(f"  {e['backend']:8} {e['worlds']:>6} worlds: no update rate, no estimate")
            continue
        print(
            f"  {e['backend']:8} {e['worlds']:>6} worlds, {e['updates_per_vector_step']:>4.0f} update(s)/vector step: "
            f"{e['env_steps_per_s']:>10,.0f} env-steps/s ({e['x_authors']:.2f}x the authors'), "
            f"{e['phase_250M_min']:,.1f} min"
        )
    print(f"wrote {out}")
    failed = [r for r in result["env"] if "error" in r] or result["updates"] is None
    if failed:
        raise SystemExit(1)


if __name__ == "__main__":
    main()
