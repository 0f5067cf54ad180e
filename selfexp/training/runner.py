"""The curriculum runner: behaviours in order, cycle after cycle, with plateau switching, retries,
weight carrying, atomic per-phase checkpoints and resume from the last complete phase."""

from __future__ import annotations

import dataclasses
import math
import sys
import time
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
import yaml
from tqdm import tqdm

from selfexp import dashboard, interrupt, rundir
from selfexp.config import TrainConfig
from selfexp.envs import BatchedMujocoEnv, deterministic_rollout, make_env
from selfexp.io import load_tensors
from selfexp.policy import PolicyNet
from selfexp.runlock import RunLock
from selfexp.training.compile import resolve_backend
from selfexp.training.plateau import PlateauDetector, PlateauStats
from selfexp.training.sac import NonFiniteLoss, SACAgent, make_agent, make_replay_buffer, network_spec

# what the replay buffer keeps of each transition
_RB_KEYS = (
    "observation",
    "action",
    ("next", "observation"),
    ("next", "reward"),
    ("next", "done"),
    ("next", "terminated"),
    ("next", "truncated"),
)


class RunConfigMismatch(ValueError):
    """The run directory holds a run of another robot, network, curriculum or seed."""


@dataclass
class AttemptResult:
    """The outcome of training one phase attempt."""

    status: str
    reason: str
    env_steps: int
    updates: int
    final_return: float
    stats: PlateauStats
    wall_time_s: float
    actor: dict[str, torch.Tensor]
    critic: dict[str, torch.Tensor]
    episodes: int = 0
    # share of the last window_episodes episodes with a task success (None: the robot reports none)
    success_rate: float | None = None
    history: list[tuple[int, float]] = field(default_factory=list)


def _spawned_seed(seed: int, *key: int) -> int:
    """A 32-bit seed of its own stream: SeedSequence(seed) with a spawn key, independent across seeds and keys."""
    return int(np.random.SeedSequence(seed, spawn_key=key).generate_state(1, np.uint32)[0])


# first spawn-key word: which kind of seed, so a phase seed and a baseline seed never share a key
_PHASE_KEY, _BASELINE_KEY = 0, 1


def phase_seed(seed: int, cycle: int, position: int, attempt: int, rule: str = "sequence") -> int:
    """The seed of one phase attempt (its env, collector, torch and reference episode).

    `sequence`: drawn from SeedSequence(seed) with spawn key (cycle, position, attempt); `authors`: their
    offset rule seed + 1000 cycle + 100 position + attempt, under which runs with neighbouring seeds share
    attempts (seed 1's attempt 0 is seed 0's attempt 1)."""
    if rule == "authors":
        return seed + 1000 * cycle + 100 * position + attempt
    return _spawned_seed(seed, _PHASE_KEY, cycle, position, attempt)


def baseline_seed(seed: int, position: int, rule: str = "sequence") -> int:
    """The seed of the random-policy baseline of the curriculum's `position`-th distinct behaviour."""
    if rule == "authors":
        return seed + 7
    return _spawned_seed(seed, _BASELINE_KEY, position)


# settings a resume may change: where and how the job runs, not what it trains (profile.cycles extends the run)
RESUMABLE_KEYS = (
    "logger",
    "runs_root",
    "device",
    "profile.cycles",
    "profile.threads",
    "profile.log_every",
    "profile.keep_cores_awake",
    "profile.compile_env",
    "sac.compile",
    "sac.compile_backend",
    "sac.vmap_qnets",
)
# what a run whose saved config predates a key did, where that is not the key's default (runs made before
# `seeding` existed used the authors' rule); any other key a run predates had its default's behaviour
_LEGACY_VALUES = {"seeding": "authors"}


def _schema_defaults(cls: type = TrainConfig) -> dict[str, Any]:
    """The schema's default of every key, flattened (groups built from their own defaults)."""
    out: dict[str, Any] = {}
    for f in dataclasses.fields(cls):
        if dataclasses.is_dataclass(f.default_factory):
            out.update({f"{f.name}.{k}": v for k, v in _schema_defaults(f.default_factory).items()})
        elif f.default is not dataclasses.MISSING:
            out[f.name] = f.default
    return out


def _flatten(d: Any, prefix: str = "") -> dict[str, Any]:
    if not isinstance(d, dict):
        return {prefix.rstrip("."): d}
    out: dict[str, Any] = {}
    for k, v in d.items():
        out.update(_flatten(v, f"{prefix}{k}.") if isinstance(v, dict) and v else {f"{prefix}{k}": v})
    return out


def _resumable(key: str) -> bool:
    return any(key == r or key.startswith(r + ".") for r in RESUMABLE_KEYS)


def config_changes(saved: dict, now: dict, accepted: list[dict] = ()) -> tuple[dict, dict]:
    """(refused, accepted) differences {key: [run's value, this command's value]} between a run's saved config
    (with the changes accepted on earlier resumes applied) and this command's."""
    before = _flatten(saved)
    for record in accepted:
        before.update({k: v[1] for k, v in record.get("changes", {}).items()})
    after = _flatten(now)
    defaults = {**_schema_defaults(), **_LEGACY_VALUES}
    refused, ok = {}, {}
    for key in sorted(set(before) | set(after)):
        old = before[key] if key in before else defaults.get(key)
        new = after.get(key)
        if old == new or (key not in before and new is None) or key not in after:
            continue  # equal, a key the run predates left at what it did, or a key this selfexp no longer has
        (ok if _resumable(key) else refused)[key] = [old, new]
    return refused, ok


class CurriculumRunner:
    """Trains one SAC policy through the configured curriculum into `run_dir`."""

    def __init__(self, cfg: TrainConfig, run_dir: str | Path, *, group: str | None = None, echo=print):
        self.cfg = cfg
        self.run_dir = Path(run_dir)
        self.group = group
        self.echo = echo
        self.device = torch.device(cfg.device)
        self.logger = None
        self._physics_threads_said: int | None = None
        probe = self._make_env(cfg.curriculum.behaviors[0], num_envs=1, seed=0)
        self.robot = probe.robot
        self.action_spec_1 = probe.action_spec
        self.control_dt = float(probe.control_dt)
        has_success = "episode_success" in probe.observation_spec.keys()
        probe.close()
        if cfg.plateau.pass_metric == "success" and not has_success:
            raise ValueError(
                f"plateau.pass_metric=success: robot {cfg.robot.name!r} reports no task success; use return"
            )
        self.spec = network_spec(cfg.network, self.robot.obs_dim, self.robot.action_dim)

    # --------------------------------------------------------------------------------- environment
    def _make_env(
        self, behavior: str, *, num_envs: int, seed: int, keep_awake: bool = False
    ) -> BatchedMujocoEnv:
        c = self.cfg
        return make_env(
            c.robot.name,
            c.behaviors[behavior],
            num_envs=num_envs,
            seed=seed,
            max_episode_steps=c.profile.max_episode_steps,
            terminate_on_fall=c.robot.terminate_on_fall,
            reset_noise_scale=c.robot.reset_noise_scale,
            xml_path=c.robot.xml_path,
            compile=c.profile.compile_env,
            device=c.device,
            keep_cores_awake=keep_awake,
        )

    # --------------------------------------------------------------------------------- manifest
    def _robot_info(self) -> dict:
        r = self.robot
        return {
            "name": r.name,
            "obs_dim": r.obs_dim,
            "action_dim": r.action_dim,
            "joint_names": list(r.joint_names),
            "joint_lower": r.joint_lower.tolist(),
            "joint_upper": r.joint_upper.tolist(),
            "observation_layout": r.observation_layout,
            "control_dt": self.control_dt,
            "max_episode_steps": self.cfg.profile.max_episode_steps,
        }

    def _curriculum_info(self) -> dict:
        c = self.cfg
        return {
            "name": c.curriculum.name,
            "behaviors": list(c.curriculum.behaviors),
            "cycles": c.profile.cycles,
            "control": c.curriculum.is_control,
            "carry": c.sac.carry,
        }

    def _config_data(self) -> dict:
        return dataclasses.asdict(self.cfg)

    def _check_resume(self) -> tuple[dict, dict] | None:
        """Refuse (RunDirError / RunConfigMismatch) a run directory this command may not continue; reads only.

        Returns (manifest, accepted setting changes) of an existing run, None for a new one."""
        if not rundir.is_run_dir(self.run_dir):
            return None
        m = rundir.read_manifest(self.run_dir)
        where = f"{self.run_dir}"
        rundir.check_compatible(m, robot=self.robot.name, network=self.spec, source=where)
        saved = m["curriculum"]
        if saved["behaviors"] != list(self.cfg.curriculum.behaviors) or m["seed"] != self.cfg.seed:
            raise RunConfigMismatch(
                f"{where}: holds curriculum {saved['name']} {saved['behaviors']} seed {m['seed']}, not "
                f"{self.cfg.curriculum.name} {list(self.cfg.curriculum.behaviors)} seed {self.cfg.seed}; "
                "use another runs_root or hydra.run.dir"
            )
        saved_config = rundir.read_train_config(self.run_dir)  # {} for a run without a saved config
        refused, accepted = config_changes(saved_config, self._config_data(), m.get("accepted_changes", []))
        if saved_config and refused:
            diffs = "; ".join(f"{k}: run {v[0]!r}, now {v[1]!r}" for k, v in refused.items())
            raise RunConfigMismatch(
                f"{where}: this command's settings differ from the run's ({diffs}); resume with the run's "
                f"settings or use another hydra.run.dir (a resume may change: {', '.join(RESUMABLE_KEYS)})"
            )
        self._incoming_weights(m)  # a corrupt incoming checkpoint is refused here, before anything is written
        return m, (accepted if saved_config else {})

    def _load_or_create_manifest(self) -> dict:
        found = self._check_resume()
        if found is not None:
            m, accepted = found
            if saved_cycles_differ := m["curriculum"]["cycles"] != self.cfg.profile.cycles:
                # more cycles extend a run; the manifest records the new length
                m["curriculum"]["cycles"] = self.cfg.profile.cycles
            unfinished = m["status"] != "finished" or m["next_phase"] < self.total_phases
            if accepted and unfinished:
                # what this resume changed, so the manifest says which settings each part of the run had
                m.setdefault("accepted_changes", []).append(
                    {"at": rundir.now_iso(), "next_phase": m["next_phase"], "changes": accepted}
                )
            if saved_cycles_differ and m["status"] == "finished" and m["next_phase"] < self.total_phases:
                m["status"] = "running"
            return m
        m = rundir.new_manifest(
            seed=self.cfg.seed,
            robot=self._robot_info(),
            network=self.spec,
            curriculum=self._curriculum_info(),
            extra={
                "profile": self.cfg.profile.name,
                "seeding": self.cfg.seeding,
                "total_env_steps": 0,
                "random_returns": {},
                "random_return_seeds": {},
                "pending": None,
            },
        )
        # the run's own copy of its settings, written once (a later command is compared with it, never
        # rewrites it), before the manifest that makes the folder a run
        rundir.write_train_config(self.run_dir, yaml.safe_dump(self._config_data(), sort_keys=False))
        rundir.write_manifest(self.run_dir, m)
        return m

    @property
    def total_phases(self) -> int:
        return self.cfg.profile.cycles * len(self.cfg.curriculum.behaviors)

    # --------------------------------------------------------------------------------- run
    def run(self) -> dict:
        """Train every remaining phase; returns the manifest. A finished run does nothing and says so."""
        # an explicit inductor without a C++ compiler fails here, before the run directory is written
        backend = resolve_backend(self.cfg.sac.compile_backend) if self.cfg.sac.compile else None
        self.run_dir.mkdir(parents=True, exist_ok=True)
        # a command that may not continue this run is refused before it takes the lock (the lock file's
        # "pid host" is the one thing taking it rewrites), then the checks run again under the lock
        self._check_resume()
        with RunLock(self.run_dir):
            return self._run_locked(backend)

    def _run_locked(self, backend: str | None) -> dict:
        rundir.clean_partial(self.run_dir)
        manifest = self._load_or_create_manifest()
        if manifest["status"] == "finished" and manifest["next_phase"] >= self.total_phases:
            self.echo(f"selfexp: run already finished ({len(manifest['phases'])} phases): {self.run_dir}")
            self.echo(summary_table(manifest))
            return manifest
        if manifest["next_phase"] > 0:
            self.echo(
                f"selfexp: resuming {self.run_dir} at phase {manifest['next_phase']}/{self.total_phases}"
            )
        else:
            self.echo(
                f"selfexp: training {self.cfg.robot.name} through {self.cfg.curriculum.name} "
                f"({self.total_phases} phases, profile {self.cfg.profile.name}, seed {self.cfg.seed}) into {self.run_dir}"
            )
        if backend is not None:
            self.echo(f"selfexp: SAC loss compiled with {backend} at the first update (once per process)")
        threads = self.cfg.profile.threads
        if threads > 0:
            torch.set_num_threads(threads)
        # the envs made below step their worlds on at most as many threads (EnvConfig.nthread=0), fewer where a
        # thread would have too little physics to pay for itself; each phase's env says how many it took
        n = torch.get_num_threads()
        self.echo(f"selfexp: {_threads(n)} for the learner")
        c = self.cfg
        self.logger = dashboard.make_logger(
            c.logger,
            exp_name=f"{c.robot.name}__{c.curriculum.name}__seed{c.seed}",
            log_dir=self.run_dir,
            group=self.group or f"{c.robot.name}-{c.curriculum.name}-{c.profile.name}",
            tags=(c.robot.name, c.curriculum.name, f"seed={c.seed}", f"profile={c.profile.name}"),
            config=dataclasses.asdict(c),
        )
        try:
            self._random_returns(manifest)
            while manifest["next_phase"] < self.total_phases:
                interrupt.check()
                self._run_phase(manifest)
            manifest["status"] = "finished"
            rundir.write_manifest(self.run_dir, manifest)
            self.echo(summary_table(manifest))
            self.echo(f"selfexp: finished; checkpoints and manifest in {self.run_dir}")
            if self.logger is not None:
                rows = summary_rows(manifest)
                dashboard.log_table(self.logger, "phases", SUMMARY_COLUMNS, rows)
        finally:
            dashboard.finish(self.logger)
            self.logger = None
        return manifest

    def _random_returns(self, manifest: dict) -> None:
        """A uniform random policy's mean episode return per behaviour, measured once per run."""
        for position, b in enumerate(dict.fromkeys(self.cfg.curriculum.behaviors)):
            if b in manifest["random_returns"]:
                continue
            seed = baseline_seed(self.cfg.seed, position, self.cfg.seeding)
            env = self._make_env(b, num_envs=min(16, self.cfg.profile.num_envs), seed=seed)
            # the random actions come from torch's global generator: seed it here (and restore it after), so
            # the baseline depends on the run's seed only, not on what consumed random numbers before
            with torch.no_grad(), torch.random.fork_rng():
                torch.manual_seed(seed)
                td = env.rollout(self.cfg.profile.max_episode_steps, break_when_any_done=False)
            manifest["random_returns"][b] = float(td["next", "reward"].sum(-2).mean())
            manifest.setdefault("random_return_seeds", {})[b] = seed
            if ("next", "episode_success") in td.keys(True):  # the share of its episodes with a success
                success = td["next", "episode_success"][..., -1, :].float().mean()
                manifest.setdefault("random_success", {})[b] = float(success)
            env.close()
            interrupt.check()
        rundir.write_manifest(self.run_dir, manifest)

    def _incoming_weights(self, manifest: dict) -> tuple[dict | None, dict | None]:
        rel = manifest["incoming"]
        if rel is None:
            return None, None
        path = self.run_dir / rel
        try:
            actor = load_tensors(path / rundir.ACTOR_FILE)
            critic = None
            if self.cfg.sac.carry == "actor_critic" and (path / rundir.CRITIC_FILE).is_file():
                critic = load_tensors(path / rundir.CRITIC_FILE)
        except (ValueError, FileNotFoundError) as exc:  # load_tensors names the file
            raise rundir.RunDirError(
                f"cannot resume: the next phase starts from {rel}, and {str(exc).splitlines()[0]}"
            ) from None
        return actor, critic

    def _run_phase(self, manifest: dict) -> None:
        c = self.cfg
        index = manifest["next_phase"]
        per_cycle = len(c.curriculum.behaviors)
        cycle, position = divmod(index, per_cycle)
        behavior = c.curriculum.behaviors[position]
        pending = manifest.get("pending")
        if not pending or pending["index"] != index:
            pending = {"index": index, "cycle": cycle, "behavior": behavior, "attempts": []}
        actor_in, critic_in = self._incoming_weights(manifest)
        attempt = len(pending["attempts"])
        while attempt <= c.plateau.max_retries:
            seed = phase_seed(c.seed, cycle, position, attempt, c.seeding)
            rel = f"{rundir.PHASES_DIR}/{rundir.attempt_dirname(index, cycle, behavior, attempt)}"
            result = self._train_attempt(index, cycle, behavior, attempt, seed, actor_in, critic_in, manifest)
            reference = self._reference(behavior, result.actor, seed)
            meta = {
                "phase": index,
                "cycle": cycle,
                "behavior": behavior,
                "attempt": attempt,
                "seed": seed,
                "status": result.status,
                "reason": result.reason,
                "env_steps": result.env_steps,
                "updates": result.updates,
                "episodes": result.episodes,
                "final_return": result.final_return,
                "return_windows": result.stats.to_dict(),
                "min_return": c.plateau.min_return_for(behavior),
                "pass_return": c.plateau.pass_return_for(behavior),
                "pass_metric": c.plateau.pass_metric,
                "success_rate": result.success_rate,
                "reference_return": float(reference["rewards"].sum()),
                "random_return": manifest["random_returns"].get(behavior),
                "incoming": manifest["incoming"],
                "wall_time_s": result.wall_time_s,
                # (phase env steps, mean return of the recent window) at every log interval
                "return_history": [[s, r] for s, r in result.history if math.isfinite(r)],
                "created": rundir.now_iso(),
            }
            rundir.write_checkpoint(
                self.run_dir, rel, actor=result.actor, critic=result.critic, meta=meta, reference=reference
            )
            pending["attempts"].append(
                {
                    "attempt": attempt,
                    "seed": seed,
                    "status": result.status,
                    "reason": result.reason,
                    "checkpoint": rel,
                    "env_steps": result.env_steps,
                    "final_return": result.final_return,
                }
            )
            manifest["total_env_steps"] += result.env_steps
            manifest["pending"] = pending
            rundir.write_manifest(self.run_dir, manifest)
            self._log({"phase/attempt_success": float(result.status == rundir.SUCCESS)}, manifest)
            if result.status == rundir.SUCCESS:
                break
            then = "retrying with a new seed" if attempt < c.plateau.max_retries else "no retries left"
            self.echo(
                f"selfexp: phase {index} (cycle {cycle}, {behavior}) attempt {attempt} failed: {result.reason}, "
                f"return {result.final_return:.1f}; {then}"
            )
            attempt += 1
        last = pending["attempts"][-1]
        if last["status"] == rundir.SUCCESS:
            status, outcome, checkpoint = rundir.SUCCESS, "success", last["checkpoint"]
            manifest["incoming"] = checkpoint
        elif c.plateau.on_fail == "accept":
            status, outcome, checkpoint = rundir.FAILED, "accepted_failed", last["checkpoint"]
            manifest["incoming"] = checkpoint
        else:
            status, outcome, checkpoint = rundir.FAILED, "reverted", None
        manifest["phases"].append(
            {
                "index": index,
                "cycle": cycle,
                "behavior": behavior,
                "status": status,
                "outcome": outcome,
                "checkpoint": checkpoint,
                "attempts": pending["attempts"],
                "final_return": last["final_return"],
                "env_steps": sum(a["env_steps"] for a in pending["attempts"]),
            }
        )
        manifest["pending"] = None
        manifest["next_phase"] = index + 1
        rundir.write_manifest(self.run_dir, manifest)
        self._log({"phase/index": index, "phase/success": float(status == rundir.SUCCESS)}, manifest)
        self.echo(
            f"selfexp: phase {index} (cycle {cycle}, {behavior}) {outcome} after {len(pending['attempts'])} "
            f"attempt(s), return {last['final_return']:.1f}"
        )

    def _reference(self, behavior: str, actor_state: dict, seed: int) -> dict[str, np.ndarray]:
        """One deterministic episode of the attempt's policy: the states the analysis compares on."""
        net = PolicyNet(self.spec)
        net.load_state_dict(actor_state)
        net.eval()
        steps = self.cfg.profile.reference_steps or self.cfg.profile.max_episode_steps
        env = self._make_env(behavior, num_envs=1, seed=seed)
        out = deterministic_rollout(env, net, steps, seed)
        env.close()
        return {
            "observations": out["observations"].astype(np.float32),
            "joint_pos": out["joint_pos"].astype(np.float32),
            "actions": out["actions"].astype(np.float32),
            "rewards": out["rewards"].astype(np.float32),
            "seed": np.asarray(seed, dtype=np.int64),
            "control_dt": np.asarray(self.control_dt, dtype=np.float64),
        }

    def _log(self, metrics: dict, manifest: dict, step: int | None = None) -> None:
        dashboard.log_metrics(self.logger, metrics, step if step is not None else manifest["total_env_steps"])

    # --------------------------------------------------------------------------------- one attempt
    def _train_attempt(
        self,
        index: int,
        cycle: int,
        behavior: str,
        attempt: int,
        seed: int,
        actor_in: dict | None,
        critic_in: dict | None,
        manifest: dict,
    ) -> AttemptResult:
        from torchrl.collectors import Collector
        from torchrl.envs import RewardSum, TransformedEnv

        c, p = self.cfg, self.cfg.profile
        torch.manual_seed(seed)
        np.random.seed(seed % 2**32)
        env = self._make_env(behavior, num_envs=p.num_envs, seed=seed, keep_awake=p.keep_cores_awake)
        if env.physics_threads != self._physics_threads_said:
            k = self._physics_threads_said = env.physics_threads
            awake = ", cores kept awake" if p.keep_cores_awake else ""
            self.echo(f"selfexp: physics of {p.num_envs} worlds on {_threads(k)}{awake}")
        tenv = TransformedEnv(env, RewardSum())
        agent: SACAgent = make_agent(c.network, c.sac, self.spec, env.action_spec, self.device)
        if actor_in is not None:
            agent.load_actor_state(actor_in)
        if critic_in is not None:
            agent.load_critic_state(critic_in)
        rb = make_replay_buffer(p.buffer_size, p.batch_size, self.device)
        frames = p.num_envs * p.steps_per_batch
        warmup = -(-p.warmup_steps // frames) * frames  # whole collector batches
        collector = Collector(
            tenv,
            agent.actor,
            frames_per_batch=frames,
            total_frames=-1,
            init_random_frames=warmup,
            device=self.device,
            auto_register_policy_transforms=False,
        )
        collector.set_seed(seed)
        detector = PlateauDetector(
            c.plateau.window_episodes,
            c.plateau.min_return_for(behavior),
            c.plateau.rel_change,
            c.plateau.std_coeff,
        )
        base_step = manifest["total_env_steps"]
        steps = updates = 0
        update_credit = 0.0
        status, reason = None, "max_steps"
        stats = detector.stats()
        history: list[tuple[int, float]] = []
        t_start = time.perf_counter()
        t_collect = t_update = 0.0
        last_log = 0
        checked_episodes = -1
        # the last window's episodes: whether each had a task success (robots that report one)
        successes: deque[bool] = deque(maxlen=c.plateau.window_episodes)
        losses: dict[str, torch.Tensor] = {}
        bar = tqdm(
            total=c.plateau.max_steps,
            desc=f"p{index:03d} c{cycle} {behavior} a{attempt}",
            unit="step",
            unit_scale=True,
            dynamic_ncols=True,
            mininterval=1.0,
            file=sys.stderr,
        )
        try:
            t0 = time.perf_counter()
            for data in collector:
                t1 = time.perf_counter()
                t_collect += t1 - t0
                n = data.numel()
                steps += n
                done = data["next", "done"].squeeze(-1)
                if bool(done.any()):
                    finished = data["next", "episode_reward"].squeeze(-1)[done]
                    detector.add(finished.tolist())
                    if ("next", "episode_success") in data.keys(True):
                        successes.extend(data["next", "episode_success"].squeeze(-1)[done].tolist())
                rb.extend(data.select(*_RB_KEYS).reshape(-1))
                if steps >= warmup and len(rb) >= p.batch_size:
                    update_credit += p.updates_per_step * p.steps_per_batch
                    while update_credit >= 1.0:
                        losses = agent.update(rb.sample())
                        updates += 1
                        update_credit -= 1.0
                t0 = time.perf_counter()
                t_update += t0 - t1
                collector.update_policy_weights_()
                bar.update(n)
                interrupt.check()  # a Ctrl-C stops here, between batches (see selfexp.interrupt)
                if steps - last_log >= p.log_every:
                    last_log = steps
                    stats = detector.stats()
                    history.append((steps, detector.recent_mean()))
                    self._log_progress(
                        data,
                        losses,
                        stats,
                        detector,
                        steps,
                        updates,
                        t_start,
                        t_collect,
                        t_update,
                        base_step + steps,
                        bar,
                    )
                    if successes:
                        rate = {"train/success_rate": float(np.mean(successes))}
                        self._log(rate, manifest, base_step + steps)
                if steps >= c.plateau.min_steps and detector.episodes != checked_episodes:
                    checked_episodes = detector.episodes  # the windows only change when episodes end
                    stats = detector.stats()
                    if stats.plateaued:
                        reason = "plateau"
                        break
                if steps >= c.plateau.max_steps:
                    break
        except NonFiniteLoss as exc:
            status, reason = rundir.FAILED, f"nan_loss: {exc}"
        finally:
            bar.close()
            collector.shutdown()
            tenv.close(raise_if_closed=False)
        stats = detector.stats()
        final = stats.mu_recent if stats.full else detector.recent_mean()
        success_rate = float(np.mean(successes)) if successes else None
        if status is None and c.plateau.pass_metric == "success":
            if success_rate is not None and success_rate >= c.plateau.pass_success:
                status = rundir.SUCCESS
            else:
                status = rundir.FAILED
                rate, need = success_rate or 0.0, c.plateau.pass_success
                reason = f"{reason}; success rate {rate:.2f} below the pass threshold {need:g}"
        if status is None:
            threshold = c.plateau.pass_return_for(behavior)
            if math.isfinite(final) and final >= threshold:
                status = rundir.SUCCESS
            else:
                status = rundir.FAILED
                reason = f"{reason}; final return {final:.1f} below the pass threshold {threshold:g}"
        return AttemptResult(
            status=status,
            reason=reason,
            env_steps=steps,
            updates=updates,
            final_return=float(final) if math.isfinite(final) else float("nan"),
            stats=stats,
            wall_time_s=time.perf_counter() - t_start,
            actor=agent.actor_state(),
            critic=agent.critic_state(),
            episodes=detector.episodes,
            history=history,
            success_rate=success_rate,
        )

    def _log_progress(
        self, data, losses, stats, detector, steps, updates, t_start, t_collect, t_update, global_step, bar
    ) -> None:
        elapsed = time.perf_counter() - t_start
        metrics: dict[str, Any] = {
            "train/episode_return": detector.recent_mean(),
            "train/episodes": detector.episodes,
            "train/reward": float(data["next", "reward"].mean()),
            "train/phase_env_steps": steps,
            "train/updates": updates,
            "time/collect_s": t_collect,
            "time/update_s": t_update,
            "time/elapsed_s": elapsed,
            "time/env_steps_per_s": steps / max(elapsed, 1e-9),
        }
        terms = data["next", "reward_terms"]
        for k in terms.keys():
            metrics[f"reward_terms/{k}"] = float(terms[k].mean())
        for k, v in losses.items():
            metrics[f"train/{k}"] = float(v)
        for k in ("mu_prev", "mu_recent", "sigma", "rel_change"):
            metrics[f"plateau/{k}"] = getattr(stats, k)
        metrics["plateau/plateaued"] = float(stats.plateaued)
        bar.set_postfix(ret=f"{detector.recent_mean():.1f}", upd=updates, refresh=False)
        dashboard.log_metrics(self.logger, {k: v for k, v in metrics.items() if _finite(v)}, global_step)


def _threads(k: int) -> str:
    return f"{k} thread{'s' if k != 1 else ''}"


def _finite(v) -> bool:
    try:
        return math.isfinite(float(v))
    except (TypeError, ValueError):
        return False


SUMMARY_COLUMNS = (
    "phase", "cycle", "behavior", "status", "attempts", "best", "final", "kept", "env_steps", "random_return",
)  # fmt: skip


def _attempt_cell(a: dict) -> str:
    return f"a{a['attempt']}:{float(a['final_return']):.1f}"


def summary_rows(manifest: dict) -> list[list]:
    """One row per phase: its best and final attempt (attempt:return), the attempt kept (`none` when the phase
    reverted to its incoming weights), and a random policy's return."""
    rows = []
    for ph in manifest["phases"]:
        attempts = ph["attempts"]
        finite = [a for a in attempts if math.isfinite(float(a["final_return"]))]
        best = max(finite or attempts, key=lambda a: float(a["final_return"]))
        kept = [a for a in attempts if ph.get("checkpoint") and a["checkpoint"] == ph["checkpoint"]]
        rows.append(
            [
                ph["index"],
                ph["cycle"],
                ph["behavior"],
                ph["outcome"],
                len(attempts),
                _attempt_cell(best),
                _attempt_cell(attempts[-1]),
                f"a{kept[0]['attempt']}" if kept else "none",
                ph["env_steps"],
                round(float(manifest["random_returns"].get(ph["behavior"], float("nan"))), 1),
            ]
        )
    return rows


def summary_table(manifest: dict) -> str:
    """The end-of-run table: each phase's status, best, final and kept attempt, and a random policy's return."""
    rows = [list(SUMMARY_COLUMNS)] + [[str(x) for x in r] for r in summary_rows(manifest)]
    widths = [max(len(r[i]) for r in rows) for i in range(len(SUMMARY_COLUMNS))]
    lines = ["  ".join(cell.rjust(w) for cell, w in zip(r, widths, strict=True)) for r in rows]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)
