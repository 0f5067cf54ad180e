"""The curriculum runner: behaviours in order, cycle after cycle, with plateau switching, retries,
weight carrying, atomic per-phase checkpoints and resume from the last complete phase."""

from __future__ import annotations

import dataclasses
import math
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch
import yaml

from selfexp import continual_world, cores, dashboard, interrupt, memory, rundir
from selfexp.config import TrainConfig
from selfexp.envs import RobotEnv, deterministic_rollout
from selfexp.io import load_tensors
from selfexp.memory import Need, SizeTooBig
from selfexp.monitor import SelfMonitor
from selfexp.policy import PolicyNet
from selfexp.runlock import RunLock
from selfexp.seeds import baseline_seed, phase_seed
from selfexp.training.callbacks import threads_text
from selfexp.training.compile import resolve_backend
from selfexp.training.env import make_train_env
from selfexp.training.phase import AttemptResult, PhaseTrainer
from selfexp.training.plan import PlannedPhase
from selfexp.training.sac import network_spec, replay_buffer_bytes

__all__ = ["AttemptResult", "CurriculumRunner", "PlannedPhase", "RunConfigMismatch", "config_changes"]


class RunConfigMismatch(ValueError):
    """The run directory holds a run of another robot, network, curriculum or seed."""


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
    "monitor",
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
        self._learner_threads_said: int | None = None
        probe = self._make_env(cfg.curriculum.behaviors[0], num_envs=1, seed=0)
        self.robot = probe.robot
        self.action_spec_1 = probe.action_spec
        self.control_dt = float(probe.control_dt)
        self.reports_success = probe.reports_success
        world_bytes = probe.bytes_per_world()
        probe.close()
        if cfg.plateau.pass_metric == "success" and not self.reports_success:
            raise ValueError(
                f"plateau.pass_metric=success: robot {cfg.robot.name!r} reports no task success; use return"
            )
        self.spec = network_spec(cfg.network, self.robot.obs_dim, self.robot.action_dim)
        self._refuse_sizes_that_cannot_fit(world_bytes)
        self.trainer = PhaseTrainer(cfg, self.spec, self.device, echo=echo)

    def _refuse_sizes_that_cannot_fit(self, world_bytes: int) -> None:
        """SizeTooBig for a replay buffer or a number of worlds whose arrays cannot fit, before any file is written."""
        p, obs, act = self.cfg.profile, self.robot.obs_dim, self.robot.action_dim
        batch = replay_buffer_bytes(
            p.num_envs * p.steps_per_batch, obs, act
        )  # a collector batch, and its copy
        worlds = f"profile.num_envs={p.num_envs}"
        too_big = memory.cannot_fit(
            [
                Need(
                    f"profile.buffer_size={p.buffer_size}",
                    "the replay buffer",
                    replay_buffer_bytes(p.buffer_size, obs, act),
                    str(self.device),
                ),
                Need(worlds, f"the physics of {p.num_envs} worlds", p.num_envs * world_bytes),
                Need(worlds, "their collector batches", 2 * batch, str(self.device)),
            ]
        )
        if too_big:
            raise SizeTooBig(too_big)

    # --------------------------------------------------------------------------------- environment
    def _make_env(self, behavior: str, *, num_envs: int, seed: int, keep_awake: bool = False) -> RobotEnv:
        return make_train_env(self.cfg, behavior, num_envs=num_envs, seed=seed, keep_awake=keep_awake)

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
            "observation_layout": r.obs_layout.records(),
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

    def _manifest_extra(self) -> dict:
        """Keys a new run's manifest has beside the common ones (a transfer run's "transfer" block)."""
        return {}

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
        now = self._curriculum_info()
        if saved["behaviors"] != now["behaviors"] or m["seed"] != self.cfg.seed:
            raise RunConfigMismatch(
                f"{where}: holds curriculum {saved['name']} {saved['behaviors']} seed {m['seed']}, not "
                f"{now['name']} {now['behaviors']} seed {self.cfg.seed}; "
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
            cycles = self._curriculum_info()["cycles"]
            if saved_cycles_differ := m["curriculum"]["cycles"] != cycles:
                # more cycles extend a run; the manifest records the new length
                m["curriculum"]["cycles"] = cycles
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
                **self._manifest_extra(),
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
                f"selfexp: training {self.cfg.robot.name} through {self._curriculum_info()['name']} "
                f"({self.total_phases} phases, profile {self.cfg.profile.name}, seed {self.cfg.seed}) into {self.run_dir}"
            )
        if backend is not None:
            self.echo(f"selfexp: SAC loss compiled with {backend} at the first update (once per process)")
        self._pick_threads()
        c = self.cfg
        self.logger = dashboard.make_logger(
            c.logger,
            exp_name=f"{c.robot.name}__{c.curriculum.name}__seed{c.seed}",
            log_dir=self.run_dir,
            group=self.group or f"{c.robot.name}-{c.curriculum.name}-{c.profile.name}",
            tags=(c.robot.name, c.curriculum.name, f"seed={c.seed}", f"profile={c.profile.name}"),
            config=dataclasses.asdict(c),
        )
        if where := dashboard.describe(self.logger):
            self.echo(f"selfexp: {where}")
        # monitor.self: each finished phase's checkpoint analysed against the previous one, in a background worker
        watch = SelfMonitor(self.cfg, self.run_dir, logger=self.logger, echo=self.echo)
        try:
            watch.after_phase(
                manifest
            )  # the pairs an earlier command left unanalysed (killed, or a full disk)
            self._random_returns(manifest)
            while manifest["next_phase"] < self.total_phases:
                interrupt.check()
                self._pick_threads()
                self._run_phase(manifest)
                watch.after_phase(manifest)
            watch.close()
            manifest["status"] = "finished"
            rundir.write_manifest(self.run_dir, manifest)
            self.echo(summary_table(manifest))
            self.echo(f"selfexp: finished; checkpoints and manifest in {self.run_dir}")
            if self.logger is not None:
                rows = summary_rows(manifest)
                dashboard.log_table(self.logger, "phases", SUMMARY_COLUMNS, rows)
            if self.reports_success:  # Continual World's metrics are task success rates
                self._continual_world_metrics()
        finally:
            watch.close(wait=False)  # after an error or Ctrl-C: the queued analyses are dropped
            dashboard.finish(self.logger)
            self.logger = None
        return manifest

    def _continual_world_metrics(self) -> None:
        """The arm's Continual World metrics (selfexp.continual_world) into the run folder and the dashboard."""
        metrics = continual_world.write_metrics(self.run_dir, seed=self.cfg.seed)
        self.echo(continual_world.metrics_table(metrics))
        if self.logger is not None:
            tasks = metrics["tasks"]
            rows = [
                [r["phase"], r["behavior"], *(r[t] for t in tasks)] for r in metrics["success_after_phase"]
            ]
            dashboard.log_table(self.logger, "continual_world_success", ["phase", "trained", *tasks], rows)

    def _pick_threads(self) -> None:
        """Size the learner's thread pool for the coming phase: profile.threads, a launcher's OMP_NUM_THREADS, or
        the cores this job may use that other processes leave free, no more than the update can use
        (selfexp.cores), measured again each phase."""
        p = self.cfg.profile
        n = cores.learner_threads(
            p.threads, cores.useful_learner_threads(p.batch_size, self.cfg.network.width)
        )
        if n != torch.get_num_threads() or self._learner_threads_said is None:
            torch.set_num_threads(n)
            # each phase's env steps its worlds on at most as many threads (EnvConfig.nthread=0), fewer where a
            # thread would have too little physics to pay for itself, and says how many it took
            self.echo(f"selfexp: {threads_text(n)} for the learner")
            self._learner_threads_said = n

    def _random_returns(self, manifest: dict) -> None:
        """A uniform random policy's mean episode return per behaviour, measured once per run."""
        for position, b in enumerate(dict.fromkeys(self._curriculum_info()["behaviors"])):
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

    # --------------------------------------------------------------------------------- what each phase is
    # (a subclass, e.g. selfexp.training.transfer_runner.TransferRunner, plans other phases)
    def plan(self, index: int, manifest: dict) -> PlannedPhase:
        """The run's `index`-th phase: its behaviour's cycle and place, plateau switching with up to
        plateau.max_retries retries, from the run's incoming checkpoint."""
        c, behaviors = self.cfg, self.cfg.curriculum.behaviors
        cycle, position = divmod(index, len(behaviors))
        seeds = tuple(
            phase_seed(c.seed, cycle, position, attempt, c.seeding)
            for attempt in range(c.plateau.max_retries + 1)
        )
        actor_in, critic_in = self._incoming_weights(manifest)
        return PlannedPhase(index, cycle, position, behaviors[position], seeds, actor_in, critic_in)

    def accept(self, manifest: dict, checkpoint: str) -> None:
        """A kept attempt becomes the next phase's incoming weights."""
        manifest["incoming"] = checkpoint

    # --------------------------------------------------------------------------------- one phase
    def _run_phase(self, manifest: dict) -> None:
        index = manifest["next_phase"]
        phase = self.plan(index, manifest)
        pending = manifest.get("pending")
        if not pending or pending["index"] != index:
            pending = {"index": index, "cycle": phase.cycle, "behavior": phase.behavior, "attempts": []}
        attempt = len(pending["attempts"])
        while attempt < len(phase.seeds):
            result = self._train_attempt(phase, attempt, manifest["total_env_steps"])
            self._keep_attempt(manifest, pending, phase, attempt, result)
            if result.status == rundir.SUCCESS:
                break
            then = "retrying with a new seed" if attempt + 1 < len(phase.seeds) else "no retries left"
            self.echo(
                f"selfexp: phase {index} (cycle {phase.cycle}, {phase.behavior}) attempt {attempt} failed: "
                f"{result.reason}, return {result.final_return:.1f}; {then}"
            )
            attempt += 1
        self._end_phase(manifest, pending, phase)

    def _keep_attempt(
        self, manifest: dict, pending: dict, phase: PlannedPhase, attempt: int, result: AttemptResult
    ) -> None:
        """The attempt's checkpoint (weights, reference episode, meta.json) and its record in the manifest."""
        behavior, seed = phase.behavior, phase.seeds[attempt]
        rel = f"{rundir.PHASES_DIR}/{rundir.attempt_dirname(phase.index, phase.cycle, behavior, attempt)}"
        clock = time.perf_counter()
        reference = self._reference(behavior, result.actor, seed)
        seconds = {"time/reference_s": time.perf_counter() - clock}
        meta = self._attempt_meta(manifest, phase, attempt, result, reference)
        clock = time.perf_counter()
        rundir.write_checkpoint(
            self.run_dir,
            rel,
            actor=result.actor,
            critic=result.critic,
            meta=meta,
            reference=reference,
            files=phase.files,
        )
        seconds["time/checkpoint_s"] = time.perf_counter() - clock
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
        self._log({"phase/attempt_success": float(result.status == rundir.SUCCESS), **seconds}, manifest)

    def _attempt_meta(
        self, manifest: dict, phase: PlannedPhase, attempt: int, result: AttemptResult, reference: dict
    ) -> dict:
        """The attempt's meta.json (docs/run_directory.md), with the phase's own keys last."""
        c, behavior = self.cfg, phase.behavior
        return {
            "phase": phase.index,
            "cycle": phase.cycle,
            "behavior": behavior,
            "attempt": attempt,
            "seed": phase.seeds[attempt],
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
            # (phase env steps, share of the recent window's episodes with a success): Continual World's
            # forward transfer reads it (selfexp.continual_world); empty for robots without success
            "success_history": [[s, r] for s, r in result.success_history],
            "created": rundir.now_iso(),
            **phase.meta,
        }

    def _end_phase(self, manifest: dict, pending: dict, phase: PlannedPhase) -> None:
        """The phase's record in the manifest: the attempt it keeps (or none), and the run moves on."""
        index, cycle, behavior = phase.index, phase.cycle, phase.behavior
        last = pending["attempts"][-1]
        if last["status"] == rundir.SUCCESS:
            status, outcome, checkpoint = rundir.SUCCESS, "success", last["checkpoint"]
            self.accept(manifest, checkpoint)
        elif self.cfg.plateau.on_fail == "accept":
            status, outcome, checkpoint = rundir.FAILED, rundir.ACCEPTED_FAILED, last["checkpoint"]
            self.accept(manifest, checkpoint)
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
    def _train_attempt(self, phase: PlannedPhase, attempt: int, base_step: int = 0) -> AttemptResult:
        """Train the phase's `attempt`-th attempt; `base_step`: the run's env steps before it."""
        self.trainer.logger = self.logger
        return self.trainer.train(phase, attempt, base_step)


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
