"""SAC update throughput (TorchRL SACLoss vs plain PyTorch vs the GEMM ceiling) and whole-loop env-steps/s
(selfexp at the demo settings vs Stable-Baselines3 SAC on Gymnasium's Ant-v5 at the same UTD).

    python benchmarks/train_throughput.py [--seconds 1] [--repeats 5] [--loop-steps 61440] [--skip-sb3] [--out ...]

Targets: our update within 1.2x of plain PyTorch at every batch size; >= 60 % of the GEMM ceiling at
batch >= 1024 on both cores; the training loop >= 1.5x SB3's env-steps/s at equal update-to-data ratio.
"""

from __future__ import annotations

import argparse
import copy
import json
import os
import statistics
import time
from pathlib import Path

import torch
from tensordict import TensorDict
from torch import nn
from torch.nn import functional as F

from selfexp.config import NetworkConfig, SACConfig
from selfexp.training.sac import make_agent, network_spec

OBS, ACT = 36, 8


def gemm_rate(threads: int, n: int = 1024, seconds: float = 2.0) -> float:
    """float32 matrix-multiply rate (FLOP/s) of an n x n x n GEMM."""
    torch.set_num_threads(threads)
    a, b = torch.randn(n, n), torch.randn(n, n)
    for _ in range(3):
        a @ b
    k, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        a @ b
        k += 1
    return 2 * n**3 * k / (time.perf_counter() - t0)


def flops_per_sample(width: int, depth: int = 2) -> float:
    """Matmul FLOPs of one SAC update per sample: 12 Q-net forwards' worth and 4 actor forwards' worth
    (critic loss fwd+bwd on 2 Q-nets, 2 target Q-nets and the next-state actor; actor loss through 2 Q-nets)."""
    q = (OBS + ACT) * width + (depth - 1) * width * width + width
    pi = OBS * width + (depth - 1) * width * width + width * 2 * ACT
    return 2.0 * (12 * q + 4 * pi)


def batch(b: int) -> TensorDict:
    return TensorDict(
        {
            "observation": torch.randn(b, OBS),
            "action": torch.rand(b, ACT) * 2 - 1,
            ("next", "observation"): torch.randn(b, OBS),
            ("next", "reward"): torch.randn(b, 1),
            ("next", "done"): torch.zeros(b, 1, dtype=torch.bool),
            ("next", "terminated"): torch.zeros(b, 1, dtype=torch.bool),
            ("next", "truncated"): torch.zeros(b, 1, dtype=torch.bool),
        },
        batch_size=[b],
    )


def selfexp_agent(width: int, sac: SACConfig):
    """selfexp's SAC agent (TorchRL's SACLoss) for the benchmark's observation and action sizes, on the CPU."""
    from torchrl.data import Bounded

    net = NetworkConfig(width=width)
    return make_agent(
        net, sac, network_spec(net, OBS, ACT), Bounded(-1.0, 1.0, shape=(1, ACT)), torch.device("cpu")
    )


class PlainSAC:
    """The same SAC update written in plain PyTorch (reference for TorchRL's overhead)."""

    def __init__(self, width: int):
        def mlp(i, o):
            return nn.Sequential(
                nn.Linear(i, width), nn.ReLU(), nn.Linear(width, width), nn.ReLU(), nn.Linear(width, o)
            )

        self.actor = mlp(OBS, 2 * ACT)
        self.q1, self.q2 = mlp(OBS + ACT, 1), mlp(OBS + ACT, 1)
        self.t1, self.t2 = copy.deepcopy(self.q1), copy.deepcopy(self.q2)
        for p in (*self.t1.parameters(), *self.t2.parameters()):
            p.requires_grad_(False)
        self.log_alpha = torch.zeros((), requires_grad=True)
        # the same optimiser settings as selfexp's agent (fused Adam), so only the loss code differs
        self.oa = torch.optim.Adam(self.actor.parameters(), 3e-4, fused=True)
        self.oq = torch.optim.Adam([*self.q1.parameters(), *self.q2.parameters()], 3e-4, fused=True)
        self.oal = torch.optim.Adam([self.log_alpha], 3e-3, fused=True)
        self.target_params = [*self.t1.parameters(), *self.t2.parameters()]
        self.params = [*self.q1.parameters(), *self.q2.parameters()]

    def _sample(self, obs):
        loc, raw = self.actor(obs).chunk(2, -1)
        scale = F.softplus(raw + 0.5413) + 1e-4
        u = loc + scale * torch.randn_like(loc)
        a = torch.tanh(u)
        logp = (torch.distributions.Normal(loc, scale).log_prob(u) - torch.log1p(-a.pow(2) + 1e-6)).sum(-1)
        return a, logp

    def update(self, td: TensorDict) -> None:
        o, a, r = td["observation"], td["action"], td["next", "reward"].squeeze(-1)
        o2, d = td["next", "observation"], td["next", "terminated"].squeeze(-1).float()
        alpha = self.log_alpha.exp()
        with torch.no_grad():
            a2, lp2 = self._sample(o2)
            x2 = torch.cat([o2, a2], -1)
            tq = torch.min(self.t1(x2), self.t2(x2)).squeeze(-1) - alpha * lp2
            y = r + 0.99 * (1 - d) * tq
        x = torch.cat([o, a], -1)
        lq = F.mse_loss(self.q1(x).squeeze(-1), y) + F.mse_loss(self.q2(x).squeeze(-1), y)
        an, lp = self._sample(o)
        xn = torch.cat([o, an], -1)
        for p in self.params:
            p.requires_grad_(False)
        qn = torch.min(self.q1(xn), self.q2(xn)).squeeze(-1)
        for p in self.params:
            p.requires_grad_(True)
        lpi = (alpha.detach() * lp - qn).mean()
        lal = -(self.log_alpha * (lp.detach() - ACT)).mean()
        for opt in (self.oa, self.oq, self.oal):
            opt.zero_grad(set_to_none=True)
        (lq + lpi + lal).backward()
        # the same gradient-norm clip as selfexp's update (sac.grad_clip = 1.0)
        nn.utils.clip_grad_norm_(self.actor.parameters(), 1.0, foreach=True)
        nn.utils.clip_grad_norm_(self.params, 1.0, foreach=True)
        self.oa.step()
        self.oq.step()
        self.oal.step()
        with torch.no_grad():
            torch._foreach_lerp_(self.target_params, self.params, 0.003)


def interleaved_rates(fns: dict, b: int, seconds: float, repeats: int) -> dict[str, float]:
    """Median samples/s of each update function, measured in turns (A B C A B C ...) so that drift in this
    VM's speed hits every variant alike."""
    for fn in fns.values():
        for _ in range(5):  # warm-up (and, for compiled variants, the one-off trace)
            fn()
    rates: dict[str, list[float]] = {k: [] for k in fns}
    for _ in range(repeats):
        for k, fn in fns.items():
            n, t0 = 0, time.perf_counter()
            while time.perf_counter() - t0 < seconds:
                fn()
                n += 1
            rates[k].append(n * b / (time.perf_counter() - t0))
    return {k: statistics.median(v) for k, v in rates.items()}


def update_rows(
    threads: int,
    seconds: float,
    repeats: int,
    compile_too: bool,
    widths: tuple[int, ...] = (150, 256),
    batches: tuple[int, ...] = (256, 1024, 4096),
) -> list[dict]:
    torch.set_num_threads(threads)
    rows = []
    for width in widths:
        for b in batches:
            torch._dynamo.reset()  # each shape traced fresh, as in a training run
            torch.manual_seed(0)
            td = batch(b)
            variants = {"torchrl": SACConfig()}
            if compile_too:
                variants["torchrl_compiled"] = SACConfig(compile=True, compile_backend="aot_eager")
                variants["torchrl_inductor"] = SACConfig(compile=True, compile_backend="inductor")
            fns = {}
            for key, sac in variants.items():
                agent = selfexp_agent(width, sac)
                fns[key] = lambda a=agent, t=td: a.update(t)
            plain = PlainSAC(width)
            fns["plain"] = lambda a=plain, t=td: a.update(t)
            rates = interleaved_rates(fns, b, seconds, repeats)
            row = {
                "threads": threads,
                "width": width,
                "batch": b,
                "flops_per_sample": flops_per_sample(width),
            }
            row.update({f"{k}_samples_per_s": v for k, v in rates.items()})
            ours = {k: v for k, v in rates.items() if k.startswith("torchrl")}
            best_key = max(ours, key=ours.__getitem__)
            best = ours[best_key]
            row["ours_best_variant"], row["ours_best_samples_per_s"] = best_key, best
            rows.append(row)
            print(f"  thr {threads} width {width:>3} batch {b:>4}: eager {rates['torchrl']:>8,.0f}"
                  + (f"  aot_eager {rates['torchrl_compiled']:>8,.0f}  inductor {rates['torchrl_inductor']:>8,.0f}"
                     if compile_too else "")
                  + f"  plain {rates['plain']:>8,.0f}  plain/ours {rates['plain'] / best:.2f}",
                  flush=True)  # fmt: skip
    return rows


def selfexp_loop(steps: int, warmup: int, overrides: list[str], app_threads: bool = False) -> dict:
    """Env-steps/s of one training phase at the demo profile's settings (walk, quadruped); with `app_threads`
    the learner's threads are the training app's own choice (selfexp.cores), else the caller's."""
    from hydra import compose, initialize_config_dir
    from omegaconf import OmegaConf

    from selfexp.config import register_configs
    from selfexp.training.experiment import experiment_for
    from selfexp.training.plan import PlannedPhase

    register_configs()
    conf = Path(__file__).resolve().parents[1] / "conf"
    with initialize_config_dir(str(conf), version_base="1.3"):
        cfg = compose("train", overrides=["profile=demo", "logger=none", f"plateau.min_steps={steps}",
                                          f"plateau.max_steps={steps}", f"profile.warmup_steps={warmup}",
                                          *overrides])  # fmt: skip
    tc = OmegaConf.to_object(cfg)
    tmp = Path("benchmarks/results/_loop_run")
    said: list[str] = []
    runner = experiment_for(tc, tmp, echo=said.append)
    if app_threads:
        runner._pick_threads()
    threads_at_start = torch.get_num_threads()
    manifest = {"total_env_steps": 0}
    t0 = time.perf_counter()
    res = runner.train_attempt(PlannedPhase(0, 0, 0, "walk", seeds=(0,)), 0, manifest["total_env_steps"])
    wall = time.perf_counter() - t0
    p = tc.profile
    return {
        "what": "selfexp training loop (demo settings, quadruped walk)",
        "env_steps": res.env_steps,
        "updates": res.updates,
        "wall_s": wall,
        "env_steps_per_s": res.env_steps / wall,
        "updates_per_env_step": p.updates_per_step / p.num_envs,
        "batch_size": p.batch_size,
        "num_envs": p.num_envs,
        "width": tc.network.width,
        "sac_compile": tc.sac.compile,
        "overrides": overrides,
        "threads_at_start": threads_at_start,
        "threads_at_end": torch.get_num_threads(),
        "said": [line for line in said if line.startswith("selfexp:")],
    }


def sb3_loop(steps: int, warmup: int, utd: float, batch_size: int, width: int) -> dict:
    import gymnasium as gym
    from stable_baselines3 import SAC

    train_freq = max(1, round(1 / utd))
    env = gym.make("Ant-v5")
    model = SAC("MlpPolicy", env, learning_starts=warmup, batch_size=batch_size, train_freq=train_freq,
                gradient_steps=1, policy_kwargs={"net_arch": [width, width]}, device="cpu", seed=0, verbose=0)  # fmt: skip
    t0 = time.perf_counter()
    model.learn(total_timesteps=steps)
    wall = time.perf_counter() - t0
    return {
        "what": "Stable-Baselines3 SAC on Gymnasium Ant-v5",
        "env_steps": steps,
        "updates": (steps - warmup) // train_freq,
        "wall_s": wall,
        "env_steps_per_s": steps / wall,
        "updates_per_env_step": 1 / train_freq,
        "batch_size": batch_size,
        "num_envs": 1,
        "width": width,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=1.0)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--loop-steps", type=int, default=61440)
    ap.add_argument("--loop-warmup", type=int, default=4096)
    ap.add_argument("--skip-sb3", action="store_true")
    ap.add_argument(
        "--loop-override",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="extra Hydra override for our training loop (repeatable), e.g. sac.compile=false",
    )
    ap.add_argument("--loops-only", action="store_true", help="skip the update table, measure the loops")
    ap.add_argument("--fixed-only", action="store_true", help="only the fixed cost per update (batch 8)")
    ap.add_argument(
        "--breakdown-only",
        action="store_true",
        help="only the matmul share of our update (and the GEMM rate it is measured against)",
    )
    ap.add_argument(
        "--threads-only",
        action="store_true",
        help="only the learner's thread choice: the demo's update at 1 thread and at every core, in turns",
    )
    ap.add_argument("--no-compile", action="store_true")
    ap.add_argument("--out", default="benchmarks/results/train_throughput.json")
    args = ap.parse_args()
    ncpu = os.cpu_count() or 1
    result: dict = {"cpus": ncpu, "torch": torch.__version__}
    if args.loops_only:
        return loops(args, result)
    if args.threads_only:
        result["thread_choice"] = thread_choice(ncpu, args)
        return write(args.out, result, merge=True)
    if args.fixed_only:
        result["fixed_cost"] = fixed_cost(ncpu, args)
        return write(args.out, result, merge=True)
    if args.breakdown_only:
        result["gemm_flops_all_threads"] = gemm_rate(ncpu)
        result["matmul_breakdown"] = matmul_breakdown(ncpu, args.seconds, result["gemm_flops_all_threads"])
        return write(args.out, result, merge=True)
    print("GEMM rate (1024^3 float32):")
    result["gemm_flops_1_thread"] = gemm_rate(1)
    result["gemm_flops_all_threads"] = gemm_rate(ncpu)
    print(f"  1 thread {result['gemm_flops_1_thread'] / 1e9:.1f} GFLOP/s, {ncpu} threads "
          f"{result['gemm_flops_all_threads'] / 1e9:.1f} GFLOP/s")  # fmt: skip
    print("SAC update, samples/s:")
    rows = update_rows(1, args.seconds, args.repeats, not args.no_compile) + update_rows(
        ncpu, args.seconds, args.repeats, not args.no_compile
    )
    for row in rows:
        gemm = result["gemm_flops_all_threads"] if row["threads"] == ncpu else result["gemm_flops_1_thread"]
        row["gemm_ceiling_samples_per_s"] = gemm / row["flops_per_sample"]
        best = row["ours_best_samples_per_s"]
        row["plain_over_ours"] = row["plain_samples_per_s"] / best
        row["fraction_of_ceiling"] = best / row["gemm_ceiling_samples_per_s"]
    result["updates"] = rows
    print(
        f"\n{'thr':>3} {'width':>5} {'batch':>5} {'ours':>9} {'(variant)':>17} {'plain':>9} {'ceiling':>9} "
        f"{'plain/ours':>10} {'%ceil':>6}"
    )
    for r in rows:
        print(f"{r['threads']:>3} {r['width']:>5} {r['batch']:>5} {r['ours_best_samples_per_s']:>9,.0f} "
              f"{r['ours_best_variant']:>17} {r['plain_samples_per_s']:>9,.0f} {r['gemm_ceiling_samples_per_s']:>9,.0f} {r['plain_over_ours']:>10.2f} "
              f"{100 * r['fraction_of_ceiling']:>5.0f}%")  # fmt: skip
    print(f"\nwhere our update's time goes ({ncpu} threads, inductor):")
    result["matmul_breakdown"] = matmul_breakdown(ncpu, args.seconds, result["gemm_flops_all_threads"])
    result["fixed_cost"] = fixed_cost(ncpu, args)
    loops(args, result)


MATMUL_OPS = ("aten::mm", "aten::bmm", "aten::addmm", "aten::baddbmm")


def matmul_breakdown(
    threads: int,
    seconds: float,
    gemm: float,
    shapes: tuple[tuple[int, int], ...] = ((150, 1024), (150, 4096), (256, 1024), (256, 4096)),
) -> list[dict]:
    """How much of our (inductor-compiled) update is matrix multiplication, and at what rate those matmuls run
    at the update's own shapes: torch.profiler's self time of the matmul kernels over 20 updates, beside the
    update's wall time without the profiler. If the update were nothing but its matmuls, it would reach
    `matmul rate / gemm` (the 1024^3 GEMM rate) of the ceiling, which bounds the `% ceil` column from above."""
    from torch.profiler import ProfilerActivity, profile

    torch.set_num_threads(threads)
    rows = []
    for width, b in shapes:
        torch._dynamo.reset()
        torch.manual_seed(0)
        agent = selfexp_agent(width, SACConfig(compile=True, compile_backend="inductor"))
        td = batch(b)
        ms = 1e3 * b / interleaved_rates({"ours": lambda a=agent, t=td: a.update(t)}, b, seconds, 3)["ours"]
        n = 20
        with profile(activities=[ProfilerActivity.CPU]) as prof:
            for _ in range(n):
                agent.update(td)
        mm_us = sum(e.self_cpu_time_total for e in prof.key_averages() if e.key in MATMUL_OPS) / n
        mm_ms = min(mm_us / 1e3, ms)
        rate = flops_per_sample(width) * b / (mm_ms / 1e3)
        rows.append({"threads": threads, "width": width, "batch": b, "update_ms": ms, "matmul_ms": mm_ms,
                     "matmul_share": mm_ms / ms, "matmul_flops": rate,
                     "matmul_only_fraction_of_ceiling": rate / gemm})  # fmt: skip
        print(f"  width {width:>3} batch {b:>4}: update {ms:6.2f} ms, of which matmuls {mm_ms:6.2f} ms "
              f"({100 * mm_ms / ms:.0f} %) at {rate / 1e9:.0f} GFLOP/s; matmuls alone would reach "
              f"{100 * rate / gemm:.0f} % of the ceiling", flush=True)  # fmt: skip
    return rows


def fixed_cost(threads: int, args) -> dict[str, float]:
    """Milliseconds per update at batch 8, where the maths is next to nothing: the per-update cost of the code
    around it (TorchRL and TensorDict for ours), width 150."""
    print("\nfixed cost per update (batch 8, width 150):")
    row = update_rows(threads, args.seconds, args.repeats, not args.no_compile, widths=(150,), batches=(8,))[
        0
    ]
    ms = {
        k.removesuffix("_samples_per_s"): 8e3 / v
        for k, v in row.items()
        if k.endswith("_samples_per_s") and not k.startswith("ours_best")
    }
    print("  " + "  ".join(f"{k} {v:.2f} ms" for k, v in ms.items()))
    return {"threads": threads, "width": 150, "batch": 8, "ms_per_update": ms}


def thread_choice(ncpu: int, args, width: int = 150, b: int = 256) -> dict:
    """Milliseconds per full SAC update at the demo's size (width 150, batch 256) with 1 learner thread and with
    every core, one agent measured in turns (`--repeats` windows of `--seconds`, median): does a second thread
    pay at the size the app gives one (selfexp.cores.useful_learner_threads)?"""
    from selfexp.cores import useful_learner_threads

    agent = selfexp_agent(width, SACConfig(compile=not args.no_compile))
    data = batch(b)
    counts = sorted({1, ncpu})
    for n in counts:  # warm-up, the compile included
        torch.set_num_threads(n)
        for _ in range(10):
            agent.update(data)
    ms: dict[int, list[float]] = {n: [] for n in counts}
    for _ in range(args.repeats):
        for n in counts:
            torch.set_num_threads(n)
            k, t0 = 0, time.perf_counter()
            while time.perf_counter() - t0 < args.seconds:
                agent.update(data)
                k += 1
            ms[n].append(1e3 * (time.perf_counter() - t0) / k)
    row = {"width": width, "batch": b, "app_threads": useful_learner_threads(b, width),
           "ms_per_update": {str(n): statistics.median(v) for n, v in ms.items()}}  # fmt: skip
    print(f"\nlearner threads at width {width}, batch {b} (the app gives {row['app_threads']}):")
    print("  " + "  ".join(f"{n} thread(s) {v:.2f} ms" for n, v in row["ms_per_update"].items()))
    return row


def write(path: str, result: dict, merge: bool) -> None:
    """Write the JSON; a partial run (`--loops-only`, `--fixed-only`) updates its keys in an existing file."""
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    if merge and out.is_file():
        result = {**json.loads(out.read_text()), **result}
    out.write_text(json.dumps(result, indent=2) + "\n")
    print(f"wrote {out}")


def loops(args, result: dict) -> None:
    """The whole-loop comparison (selfexp demo settings vs SB3 at the same UTD), written with `result`."""
    torch.set_num_threads(os.cpu_count() or 1)
    print("\nwhole training loop:")
    ours = selfexp_loop(args.loop_steps, args.loop_warmup, args.loop_override)
    print(f"  {ours['what']}: {ours['env_steps_per_s']:,.0f} env-steps/s "
          f"({ours['updates']} updates, UTD {ours['updates_per_env_step']:.3f})")  # fmt: skip
    result["loops"] = [ours]
    if not args.skip_sb3:
        sb3 = sb3_loop(
            args.loop_steps, args.loop_warmup, ours["updates_per_env_step"], ours["batch_size"], ours["width"]
        )
        print(f"  {sb3['what']}: {sb3['env_steps_per_s']:,.0f} env-steps/s ({sb3['updates']} updates, "
              f"UTD {sb3['updates_per_env_step']:.3f})")  # fmt: skip
        result["loops"].append(sb3)
        result["loop_speedup_vs_sb3"] = ours["env_steps_per_s"] / sb3["env_steps_per_s"]
        print(f"  speed-up over SB3: {result['loop_speedup_vs_sb3']:.2f}x (target 1.5x)")
    write(args.out, result, merge=args.loops_only)


if __name__ == "__main__":
    main()
