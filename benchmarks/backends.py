"""Physics steps per second of the batched env on each physics backend (MuJoCo C, MJX), whole env steps and physics.

    python benchmarks/backends.py [--robot quadruped] [--worlds 64 1024] [--device cpu] [--seconds 2] [--repeats 3]

A "physics step" is one mj_step of one world (the env takes 2 per control step). `env` rows time
`step_and_maybe_reset` with random actions (physics, observations, rewards, resets); `physics` rows the backend's
physics step alone (controls in, the float32 state rows out). Worlds first walk one simulated second off the home
pose, so the timed steps have their feet on the floor. MJX needs the `gpu` extra (docs/gpu.md); its compile time
(the first step) is printed apart and not timed.
"""

from __future__ import annotations

import argparse
import time

import torch

from selfexp.envs import make_env

try:
    from env_throughput import _rate
except ImportError:  # imported as benchmarks.backends
    from benchmarks.env_throughput import _rate


def measure(backend: str, robot: str, n: int, device: str, seconds: float, repeats: int) -> dict:
    env = make_env(robot, "walk", num_envs=n, seed=0, backend=backend, device=device)
    sub, nu = env.cfg.substeps, env.action_spec.shape[-1]
    actions = torch.rand(16, n, nu, generator=torch.Generator().manual_seed(0)).mul(2).sub(1).to(device)
    td, i = env.reset(), [0]
    t0 = time.perf_counter()
    td.set("action", actions[0])
    td = env.step_and_maybe_reset(td)[1]
    first_s = time.perf_counter() - t0
    for k in range(round(1.0 / env.control_dt)):
        td = env.step_and_maybe_reset(td.set("action", actions[k % 16]))[1]

    def env_step():
        nonlocal td
        i[0] += 1
        td = env.step_and_maybe_reset(td.set("action", actions[i[0] % 16]))[1]

    def physics_step():
        i[0] += 1
        env._set_controls(actions[i[0] % 16])
        env._physics_step()
        env._stepped_state()
        if backend == "mjx":
            env._rows.block_until_ready()

    row = {
        "backend": backend,
        "worlds": n,
        "first_step_s": first_s,
        "env": _rate(env_step, n * sub, seconds, repeats),
        "physics": _rate(physics_step, n * sub, seconds, repeats),
        "threads": env.physics_threads,
        "substeps": sub,
    }
    env.close()
    return row


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robot", default="quadruped")
    ap.add_argument("--worlds", type=int, nargs="+", default=[64, 1024])
    ap.add_argument("--backends", nargs="+", default=["mujoco", "mjx"])
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--seconds", type=float, default=2.0)
    ap.add_argument("--repeats", type=int, default=3)
    a = ap.parse_args()
    print(
        f"{a.robot} on {a.device}, torch threads {torch.get_num_threads()}; physics steps/s (median of {a.repeats})"
    )
    print(f"{'backend':8} {'worlds':>6} {'env':>10} {'physics':>10}  first step")
    for n in a.worlds:
        for backend in a.backends:
            r = measure(backend, a.robot, n, a.device, a.seconds, a.repeats)
            where = "XLA" if backend == "mjx" else f"{r['threads']} MuJoCo thread(s)"
            print(
                f"{backend:8} {n:6d} {r['env']:10.0f} {r['physics']:10.0f}  {r['first_step_s']:.1f} s ({where})",
                flush=True,
            )


if __name__ == "__main__":
    main()
