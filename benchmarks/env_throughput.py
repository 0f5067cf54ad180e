"""Physics steps per second of selfexp's batched env beside MuJoCo alone, Gymnasium's Ant-v5 and TorchRL's GymEnv.

    python benchmarks/env_throughput.py [--seconds 2] [--repeats 3] [--out benchmarks/results/env_throughput.json]

A "physics step" is one mj_step of one world: our env does 2 per control step (1/120 s each), Ant-v5 does 5.
With `--robot sawyer [--task hammer-v3]` the rows are env steps per second of Meta-World's Sawyer instead: our env
(Meta-World's task envs behind EnvBase) at 1/8/64 worlds beside one Meta-World env and Gymnasium's vector envs.
Prints a table and writes JSON. Targets: the batched quadruped env at num_envs=64 reaches >= 90 % of MuJoCo's
multithreaded physics-only rate for the same model and substeps, and >= 3x Gymnasium's single Ant-v5 env.
"""

from __future__ import annotations

import argparse
import functools
import importlib.metadata
import json
import os
import platform
import statistics
import sys
import time
from pathlib import Path

import mujoco
import numpy as np
import torch
from mujoco import rollout

from selfexp.config.behavior import METAWORLD_TASKS
from selfexp.envs import awake, make_env
from selfexp.robots import robot_model

METAWORLD_BEHAVIOR = {task: name for name, task in METAWORLD_TASKS.items()}

SUBSTEPS = 2


def _rate(fn, units_per_call: int, seconds: float, repeats: int) -> float:
    """Median units/s of `fn` over `repeats` timed windows of about `seconds` each."""
    fn()
    rates = []
    for _ in range(repeats):
        n, t0 = 0, time.perf_counter()
        while time.perf_counter() - t0 < seconds:
            fn()
            n += 1
        rates.append(n * units_per_call / (time.perf_counter() - t0))
    return statistics.median(rates)


def mujoco_single_thread(robot: str, seconds: float, repeats: int) -> float:
    m = robot_model(robot).model
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, 0)
    rng = np.random.default_rng(0)
    ctrl = rng.uniform(-1, 1, size=(4096, m.nu))
    i = [0]

    def step():
        d.ctrl[:] = ctrl[i[0] % 4096]
        i[0] += 1
        mujoco.mj_step(m, d, nstep=SUBSTEPS)
        if i[0] % 1000 == 0:
            mujoco.mj_resetDataKeyframe(m, d, 0)

    return _rate(step, SUBSTEPS, seconds, repeats)


def mujoco_rollout(
    robot: str, n: int, nthread: int, seconds: float, repeats: int, keep_awake: bool = False
) -> float:
    """mujoco.rollout on a persistent pool, one control step per call (the same call shape as our env);
    the best of MuJoCo's default chunking and one chunk per thread; keep_awake: with selfexp's spinners
    (EnvConfig.keep_cores_awake) holding the cores out of idle halts meanwhile."""
    with awake.held(keep_awake):
        return max(
            _mujoco_rollout(robot, n, nthread, seconds, repeats, chunk) for chunk in (None, -(-n // nthread))
        )


def _mujoco_rollout(
    robot: str, n: int, nthread: int, seconds: float, repeats: int, chunk: int | None
) -> float:
    r = robot_model(robot)
    m = r.model
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, 0)
    st0 = np.zeros(r.nstate)
    mujoco.mj_getState(m, d, st0, mujoco.mjtState.mjSTATE_FULLPHYSICS)
    state = np.tile(st0, (n, 1))
    # the same action stream as `selfexp_env` (64 random action batches, cycled): physics cost depends on the
    # motion (contacts), so the limit and our env must simulate the same thing
    acts = _action_stream(n, m.nu).double().numpy()
    ctrl = np.zeros((n, SUBSTEPS, m.nu))
    out = np.zeros((n, SUBSTEPS, r.nstate))
    sens = np.zeros((n, SUBSTEPS, m.nsensordata))
    ws = np.zeros((n, m.nv))
    datas = [mujoco.MjData(m) for _ in range(nthread)]
    models = [m] * n
    calls = [0]
    with rollout.Rollout(nthread=nthread) as pool:

        def step():
            np.copyto(ctrl, acts[calls[0] % 64][:, None, :])
            pool.rollout(models, datas, state, ctrl, skip_checks=True, nstep=SUBSTEPS, initial_warmstart=ws,
                         state=out, sensordata=sens, chunk_size=chunk)  # fmt: skip
            np.copyto(state, out[:, -1])
            calls[0] += 1
            if calls[0] % 1000 == 0:
                state[:] = st0

        return _rate(step, n * SUBSTEPS, seconds, repeats)


def _action_stream(n: int, nu: int) -> torch.Tensor:
    """64 batches of uniform random actions in [-1, 1] (seeded), cycled by every benchmark loop."""
    g = torch.Generator().manual_seed(0)
    return torch.rand(64, n, nu, generator=g) * 2 - 1


def selfexp_env(
    robot: str,
    n: int,
    seconds: float,
    repeats: int,
    compile_env: bool,
    physics: bool = True,
    nthread: int = 0,
    keep_awake: bool = False,
) -> tuple[float, int]:
    """Our env through TorchRL's step_and_maybe_reset, and how many threads stepped its physics.

    nthread=0 is the env's default, chosen as the training app chooses it: at most one thread per core,
    fewer where a thread would have too little physics (EnvConfig.min_physics_ms_per_thread). physics=False
    skips the MuJoCo call (a diagnostic: what TorchRL and our observation/reward code cost on their own);
    keep_awake sets EnvConfig.keep_cores_awake."""
    before = torch.get_num_threads()
    torch.set_num_threads(os.cpu_count() or 1)  # what the training app's learner has when it makes its envs
    try:
        env = make_env(
            robot,
            "walk",
            num_envs=n,
            seed=0,
            compile=compile_env,
            nthread=nthread,
            keep_cores_awake=keep_awake,
        )
    finally:
        torch.set_num_threads(before)
    actions = _action_stream(n, env.action_spec.shape[-1])
    if not physics:
        env._physics_step = lambda: None
    td = env.reset()
    i = [0]

    def step():
        nonlocal td
        td.set("action", actions[i[0] % 64])
        i[0] += 1
        _, td = env.step_and_maybe_reset(td)

    rate = _rate(step, n * SUBSTEPS, seconds, repeats)
    threads = env.physics_threads
    env.close()
    return rate, threads


def gym_ant(vector: int, seconds: float, repeats: int, mode: str = "sync") -> float:
    import gymnasium as gym

    if vector == 0:
        env = gym.make("Ant-v5")
        env.reset(seed=0)
        acts = np.random.default_rng(0).uniform(-1, 1, size=(4096, 8)).astype(np.float32)
        i = [0]

        def step():
            _o, _r, term, trunc, _ = env.step(acts[i[0] % 4096])
            i[0] += 1
            if term or trunc:
                env.reset()

        rate = _rate(step, 5, seconds, repeats)
    else:
        env = gym.make_vec("Ant-v5", num_envs=vector, vectorization_mode=mode)
        env.reset(seed=0)
        acts = np.random.default_rng(0).uniform(-1, 1, size=(64, vector, 8)).astype(np.float32)
        i = [0]

        def step():
            env.step(acts[i[0] % 64])
            i[0] += 1

        rate = _rate(step, 5 * vector, seconds, repeats)
    env.close()
    return rate


def torchrl_gym_ant(seconds: float, repeats: int) -> float:
    from torchrl.envs import GymEnv

    env = GymEnv("Ant-v5")
    env.set_seed(0)
    td = env.reset()

    def step():
        nonlocal td
        td = env.rand_action(td)
        _, td = env.step_and_maybe_reset(td)

    rate = _rate(step, 5, seconds, repeats)
    env.close()
    return rate


def _metaworld_loop(envs, seconds: float, repeats: int) -> float:
    """Env steps/s of plain Meta-World envs stepped one after another with random actions (reset at 200 steps)."""
    rng = np.random.default_rng(0)
    for e in envs:
        e.reset()
    t = [0]

    def step():
        for e in envs:
            e.step(rng.uniform(-1, 1, 4).astype(np.float32))
        t[0] += 1
        if t[0] % 200 == 0:
            for e in envs:
                e.reset()

    return _rate(step, len(envs), seconds, repeats)


def _gym_metaworld(task: str, seed: int):
    """Gymnasium's Meta-World/MT1 env with CW's 200-step limit (importable, so AsyncVectorEnv's workers build it)."""
    import gymnasium as gym
    import metaworld  # noqa: F401  (registers the Meta-World/* ids in this process)

    return gym.make(
        "Meta-World/MT1", env_name=task, seed=seed, max_episode_steps=200, disable_env_checker=True
    )


def sawyer_main(args) -> None:
    """The --robot sawyer table: env steps/s (one control step of one world), Meta-World v3."""
    import gymnasium as gym

    from selfexp.envs.metaworld import task_benchmark, task_world

    task, s, r = args.task, args.seconds, args.repeats
    sizes = [int(x) for x in (args.sizes or "1,8,64").split(",")]
    rows = []

    def add(what, n, rate):
        rows.append({"what": what, "num_envs": n, "env_steps_per_s": rate})
        print(f"  {what:<58} {n:>5} {rate:>12,.0f}", flush=True)

    def make_gym(i):
        return functools.partial(_gym_metaworld, task, i)

    print(f"{task}: {'what':<52} {'N':>5} {'env steps/s':>12}")
    mt1 = task_benchmark(task, 0)
    add("Meta-World env, SawyerXYZEnv.step loop", 1, _metaworld_loop([task_world(mt1, task, 0)], s, r))
    single = make_gym(0)()
    single.reset(seed=0)
    single.action_space.seed(0)

    def gym_step():
        *_, term, trunc, _ = single.step(single.action_space.sample())
        if term or trunc:
            single.reset()

    add("Gymnasium make('Meta-World/MT1'), single env", 1, _rate(gym_step, 1, s, r))
    single.close()
    for mode, cls in (("Sync", gym.vector.SyncVectorEnv), ("Async", gym.vector.AsyncVectorEnv)):
        for n in (2, 8):
            venv = cls([make_gym(i) for i in range(n)])
            venv.reset(seed=0)
            venv.action_space.seed(0)
            add(
                f"Gymnasium {mode}VectorEnv",
                n,
                _rate(lambda v=venv: v.step(v.action_space.sample()), n, s, r),
            )
            venv.close()
    names = {
        "mujoco": "selfexp MetaWorldEnv (Meta-World's envs in a loop)",
        "batched": "selfexp BatchedMetaWorldEnv (robot.backend=batched)",
    }
    for backend, what in names.items():
        for n in sizes:
            env = make_env("sawyer", METAWORLD_BEHAVIOR[task], num_envs=n, seed=0, backend=backend)
            td = env.reset()

            def step(env=env):
                nonlocal td
                td = env.rand_action(td)
                _, td = env.step_and_maybe_reset(td)

            add(what, n, _rate(step, n, s, r))
            env.close()
    single_rate = rows[0]["env_steps_per_s"]
    print()
    for what in names.values():
        ours = {x["num_envs"]: x["env_steps_per_s"] for x in rows if x["what"] == what}
        rel = ", ".join(f"{n} worlds {v / single_rate:.2f}x" for n, v in ours.items())
        print(f"{what.split(' (')[0]} relative to one Meta-World env: {rel}")
    out = Path(args.out or "benchmarks/results/env_throughput_sawyer.json")
    out.parent.mkdir(parents=True, exist_ok=True)
    meta = {"robot": "sawyer", "task": task, "cpus": os.cpu_count(), "mujoco": mujoco.__version__,
            "metaworld": importlib.metadata.version("metaworld"), "seconds": s, "repeats": r}  # fmt: skip
    out.write_text(json.dumps({"meta": meta, "rows": rows}, indent=2) + "\n")
    print(f"wrote {out}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=2.0)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--robot", default="quadruped")
    ap.add_argument("--sizes", default=None, help="numbers of worlds (default 1,16,64,256; sawyer 1,8,64)")
    ap.add_argument(
        "--out", default=None, help="JSON file (default benchmarks/results/env_throughput[_sawyer].json)"
    )
    ap.add_argument("--task", default="hammer-v3", help="the Meta-World task of --robot sawyer")
    ap.add_argument("--no-compile", action="store_true", help="skip the torch.compile'd env rows")
    args = ap.parse_args()
    torch.set_num_threads(1)
    if args.robot == "sawyer":
        return sawyer_main(args)
    args.out = args.out or "benchmarks/results/env_throughput.json"
    sizes = [int(s) for s in (args.sizes or "1,16,64,256").split(",")]
    ncpu = os.cpu_count() or 1
    s, r = args.seconds, args.repeats
    rows = []

    def add(what, n, rate, **kw):
        rows.append({"what": what, "num_envs": n, "physics_steps_per_s": rate, **kw})
        extra = f"   (physics on {kw['physics_threads']})" if "physics_threads" in kw else ""
        print(f"  {what:<58} {n:>5} {rate:>12,.0f}{extra}", flush=True)

    can_keep_awake = sys.platform.startswith("linux") and ncpu > 1
    print(f"{'what':<60} {'N':>5} {'physics steps/s':>15}")
    add("MuJoCo mj_step loop, 1 thread", 1, mujoco_single_thread(args.robot, s, r))
    for n in sizes:
        add(f"MuJoCo rollout, {ncpu} threads (physics only)", n, mujoco_rollout(args.robot, n, ncpu, s, r))
        if can_keep_awake:
            rate = mujoco_rollout(args.robot, n, ncpu, s, r, keep_awake=True)
            add(f"MuJoCo rollout, {ncpu} threads, cores kept awake (physics only)", n, rate)
        add("MuJoCo rollout, 1 thread", n, mujoco_rollout(args.robot, n, 1, s, r))
        rate, k = selfexp_env(args.robot, n, s, r, False)
        add("selfexp batched env (eager)", n, rate, physics_threads=k)
        if not args.no_compile:
            rate, k = selfexp_env(args.robot, n, s, r, True)
            add("selfexp batched env (compiled obs/reward)", n, rate, physics_threads=k)
        if ncpu > 1 and n > 1:
            rate, k = selfexp_env(args.robot, n, s, r, not args.no_compile, nthread=ncpu)
            add(f"selfexp batched env, physics forced on {ncpu} threads", n, rate, physics_threads=k)
        if can_keep_awake and n > 1:
            rate, k = selfexp_env(args.robot, n, s, r, not args.no_compile, keep_awake=True)
            add("selfexp batched env, keep_cores_awake=true", n, rate, physics_threads=k)
        if n == 64:
            rate, k = selfexp_env(args.robot, n, s, r, not args.no_compile, physics=False)
            add("selfexp env with physics skipped (overhead only)", n, rate)
    add("Gymnasium Ant-v5, single env", 1, gym_ant(0, s, r))
    if can_keep_awake:  # the baseline under the same condition as our kept-awake row
        with awake.held():
            add("Gymnasium Ant-v5, single env, cores kept awake", 1, gym_ant(0, s, r))
    add("Gymnasium Ant-v5, SyncVectorEnv", 8, gym_ant(8, s, r, "sync"))
    add("Gymnasium Ant-v5, AsyncVectorEnv", 8, gym_ant(8, s, r, "async"))
    add("TorchRL GymEnv(Ant-v5), single env", 1, torchrl_gym_ant(s, r))

    def get(what, n):
        return next(
            x["physics_steps_per_s"] for x in rows if x["what"].startswith(what) and x["num_envs"] == n
        )

    # the limit is the best MuJoCo does on every core, with or without the cores kept awake
    limit64 = max((x["physics_steps_per_s"] for x in rows if x["num_envs"] == 64
                   and x["what"].startswith(f"MuJoCo rollout, {ncpu} threads")), default=None)  # fmt: skip
    # and Gymnasium's single env at its best, with or without them
    gym1 = max(x["physics_steps_per_s"] for x in rows if x["what"].startswith("Gymnasium Ant-v5, single"))
    targets = {}
    labels = ("selfexp batched env (eager)", "selfexp batched env (compiled obs/reward)",
              "selfexp batched env, keep_cores_awake=true")  # fmt: skip
    for label in labels:  # nothing at 64 when --sizes leaves it out
        try:
            ours = get(label, 64)
        except StopIteration:
            continue
        targets[label] = {
            "fraction_of_mujoco_multithreaded_at_64": ours / limit64,
            "meets_90_percent": ours / limit64 >= 0.9,
            "times_gymnasium_single_ant_v5": ours / gym1,
            "meets_3x": ours / gym1 >= 3.0,
        }
    if limit64 is None:
        print("\ntargets are judged at num_envs=64, which --sizes left out")
    else:
        print("\ntargets at num_envs=64:")
    for k, v in targets.items():
        print(f"  {k}: {100 * v['fraction_of_mujoco_multithreaded_at_64']:.0f}% of MuJoCo multithreaded "
              f"(target 90%), {v['times_gymnasium_single_ant_v5']:.1f}x Gymnasium Ant-v5 (target 3x)")  # fmt: skip
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    meta = {"robot": args.robot, "substeps": SUBSTEPS, "cpus": ncpu, "machine": platform.processor() or platform.machine(),
            "mujoco": mujoco.__version__, "torch": torch.__version__, "seconds": s, "repeats": r}  # fmt: skip
    out.write_text(json.dumps({"meta": meta, "rows": rows, "targets": targets}, indent=2) + "\n")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
