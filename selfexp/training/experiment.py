"""One experiment object for every kind of run: it runs a `RunPlan` (a curriculum's phases, a transfer run's)
into its run directory under the run's writer lock, resuming from the last complete phase, with each phase's
retries, atomic checkpoints and manifest records, the run's logger and its run callbacks (the self monitor,
Continual World's metrics)."""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

import torch
import yaml

from selfexp import continual_world, cores, dashboard, interrupt, rundir
from selfexp.config import TrainConfig
from selfexp.io import load_tensors
from selfexp.monitor import SelfMonitor
from selfexp.runlock import RunLock
from selfexp.training.attempt_records import attempt_entry, attempt_meta, phase_entry, reference_episode
from selfexp.training.callbacks import threads_text
from selfexp.training.compile import resolve_backend
from selfexp.training.env import RunEnvInfo, probe_env, random_baselines
from selfexp.training.phase import AttemptResult, PhaseTrainer, Weights
from selfexp.training.plan import INCOMING, PlannedPhase, RunCallback, RunPlan, curriculum_plan
from selfexp.training.resume import check_resume, continued_manifest
from selfexp.training.summary import SUMMARY_COLUMNS, summary_rows, summary_table


class Experiment:
    """Runs `plan` into `run_dir`: every phase not yet done, each up to its seeds' number of attempts."""

    def __init__(
        self,
        cfg: TrainConfig,
        run_dir: str | Path,
        plan: RunPlan,
        env: RunEnvInfo,
        *,
        callbacks: list[RunCallback] | None = None,
        group: str | None = None,
        echo=print,
    ):
        self.cfg, self.run_dir, self.plan, self.env = cfg, Path(run_dir), plan, env
        self.group, self.echo = group, echo
        self.spec = env.network_spec(cfg)
        self.callbacks = default_callbacks(cfg, self.run_dir, env, echo) if callbacks is None else callbacks
        self.trainer = PhaseTrainer(cfg, self.spec, torch.device(cfg.device), echo=echo)
        self.logger = None
        self._learner_threads_said: int | None = None

    # --------------------------------------------------------------------------------- the run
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

    def _check_resume(self) -> tuple[dict, dict] | None:
        found = check_resume(self.run_dir, self.cfg, self.plan, robot=self.env.robot.name, spec=self.spec)
        if found is not None and found[0]["incoming"] is not None:
            self._weights(
                INCOMING, found[0]
            )  # a corrupt incoming checkpoint is refused here, before any write
        return found

    def _manifest(self) -> dict:
        """The run's manifest: the one it has (continued), or a new run's, written with the run's settings."""
        found = self._check_resume()
        if found is not None:
            return continued_manifest(*found, self.plan)
        m = rundir.new_manifest(
            seed=self.cfg.seed,
            robot=self.env.robot_info(self.cfg),
            network=self.spec,
            curriculum=self.plan.curriculum,
            extra={
                **self.plan.extra,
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
        rundir.write_train_config(self.run_dir, yaml.safe_dump(dataclasses.asdict(self.cfg), sort_keys=False))
        rundir.write_manifest(self.run_dir, m)
        return m

    def _run_locked(self, backend: str | None) -> dict:
        rundir.clean_partial(self.run_dir)
        manifest = self._manifest()
        total = self.plan.total
        if manifest["status"] == "finished" and manifest["next_phase"] >= total:
            self.echo(f"selfexp: run already finished ({len(manifest['phases'])} phases): {self.run_dir}")
            self.echo(summary_table(manifest))
            return manifest
        self.echo(self._opening_line(manifest))
        if backend is not None:
            self.echo(f"selfexp: SAC loss compiled with {backend} at the first update (once per process)")
        self._pick_threads()
        self.logger = self._make_logger()
        try:
            for cb in self.callbacks:
                cb.on_start(self, manifest)
            self._random_returns(manifest)
            while manifest["next_phase"] < total:
                interrupt.check()
                self._pick_threads()
                self._run_phase(manifest, self.plan.phases[manifest["next_phase"]])
                for cb in self.callbacks:
                    cb.after_phase(manifest)
            for cb in self.callbacks:
                cb.on_phases_done(manifest)
            manifest["status"] = "finished"
            rundir.write_manifest(self.run_dir, manifest)
            self.echo(summary_table(manifest))
            self.echo(f"selfexp: finished; checkpoints and manifest in {self.run_dir}")
            if self.logger is not None:
                dashboard.log_table(self.logger, "phases", SUMMARY_COLUMNS, summary_rows(manifest))
            for cb in self.callbacks:
                cb.on_finished(manifest)
        finally:
            for cb in self.callbacks:
                cb.close(wait=False)  # after an error or Ctrl-C: what they queued is dropped
            dashboard.finish(self.logger)
            self.logger = None
        return manifest

    def _opening_line(self, manifest: dict) -> str:
        if manifest["next_phase"] > 0:
            return f"selfexp: resuming {self.run_dir} at phase {manifest['next_phase']}/{self.plan.total}"
        c = self.cfg
        return (
            f"selfexp: training {c.robot.name} through {self.plan.curriculum['name']} ({self.plan.total} phases, "
            f"profile {c.profile.name}, seed {c.seed}) into {self.run_dir}"
        )

    def _make_logger(self):
        c = self.cfg
        logger = dashboard.make_logger(
            c.logger,
            exp_name=f"{c.robot.name}__{c.curriculum.name}__seed{c.seed}",
            log_dir=self.run_dir,
            group=self.group or f"{c.robot.name}-{c.curriculum.name}-{c.profile.name}",
            tags=(c.robot.name, c.curriculum.name, f"seed={c.seed}", f"profile={c.profile.name}"),
            config=dataclasses.asdict(c),
        )
        if where := dashboard.describe(logger):
            self.echo(f"selfexp: {where}")
        return logger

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
        random_baselines(self.cfg, self.plan.behaviors, manifest)
        rundir.write_manifest(self.run_dir, manifest)

    # --------------------------------------------------------------------------------- one phase
    def _weights(self, start: str | Path | None, manifest: dict) -> Weights:
        """The (actor, critic) a phase's attempts start from; the critic only under sac.carry=actor_critic."""
        if start is None or (start == INCOMING and manifest["incoming"] is None):
            return None, None
        path = self.run_dir / manifest["incoming"] if start == INCOMING else Path(start)
        try:
            actor = load_tensors(path / rundir.ACTOR_FILE)
            critic = None
            if self.cfg.sac.carry == "actor_critic" and (path / rundir.CRITIC_FILE).is_file():
                critic = load_tensors(path / rundir.CRITIC_FILE)
        except (ValueError, FileNotFoundError) as exc:  # load_tensors names the file
            if start != INCOMING:
                raise
            raise rundir.RunDirError(
                f"cannot resume: the next phase starts from {manifest['incoming']}, and {str(exc).splitlines()[0]}"
            ) from None
        return actor, critic

    def _run_phase(self, manifest: dict, phase: PlannedPhase) -> None:
        """The phase's attempts (an interrupted phase goes on at its next attempt), then its record."""
        weights = self._weights(phase.start, manifest)
        pending = manifest.get("pending")
        if not pending or pending["index"] != phase.index:
            pending = {"index": phase.index, "cycle": phase.cycle, "behavior": phase.behavior, "attempts": []}
        attempt = len(pending["attempts"])
        while attempt < len(phase.seeds):
            result = self.train_attempt(phase, attempt, manifest["total_env_steps"], weights)
            self._keep_attempt(manifest, pending, phase, attempt, result)
            if result.status == rundir.SUCCESS:
                break
            then = "retrying with a new seed" if attempt + 1 < len(phase.seeds) else "no retries left"
            self.echo(
                f"selfexp: phase {phase.index} (cycle {phase.cycle}, {phase.behavior}) attempt {attempt} failed: "
                f"{result.reason}, return {result.final_return:.1f}; {then}"
            )
            attempt += 1
        self._end_phase(manifest, pending, phase)

    def train_attempt(
        self, phase: PlannedPhase, attempt: int, base_step: int = 0, weights: Weights = (None, None)
    ) -> AttemptResult:
        """Train the phase's `attempt`-th attempt from `weights`; `base_step`: the run's env steps before it."""
        self.trainer.logger = self.logger
        return self.trainer.train(phase, attempt, base_step, weights)

    def _keep_attempt(
        self, manifest: dict, pending: dict, phase: PlannedPhase, attempt: int, result: AttemptResult
    ) -> None:
        """The attempt's checkpoint (weights, reference episode, meta.json) and its record in the manifest."""
        behavior, seed = phase.behavior, phase.seeds[attempt]
        rel = f"{rundir.PHASES_DIR}/{rundir.attempt_dirname(phase.index, phase.cycle, behavior, attempt)}"
        clock = time.perf_counter()
        reference = self._reference(behavior, result.actor, seed)
        seconds = {"time/reference_s": time.perf_counter() - clock}
        meta = attempt_meta(self.cfg, manifest, phase, attempt, result, reference)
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
        pending["attempts"].append(attempt_entry(attempt, seed, result, rel).to_dict())
        manifest["total_env_steps"] += result.env_steps
        manifest["pending"] = pending
        rundir.write_manifest(self.run_dir, manifest)
        self._log({"phase/attempt_success": float(result.status == rundir.SUCCESS), **seconds}, manifest)

    def _reference(self, behavior: str, actor_state: dict, seed: int) -> dict:
        return reference_episode(self.cfg, self.spec, behavior, actor_state, seed, self.env.control_dt)

    def _end_phase(self, manifest: dict, pending: dict, phase: PlannedPhase) -> None:
        """The phase's record in the manifest: the attempt it keeps (or none), and the run moves on."""
        record = phase_entry(phase, pending["attempts"], self.cfg.plateau.on_fail)
        if phase.carries and record.checkpoint is not None:
            manifest["incoming"] = record.checkpoint  # the next phase's incoming weights
        manifest["phases"].append(record.to_dict())
        manifest["pending"] = None
        manifest["next_phase"] = phase.index + 1
        rundir.write_manifest(self.run_dir, manifest)
        self._log(
            {"phase/index": phase.index, "phase/success": float(record.status == rundir.SUCCESS)}, manifest
        )
        self.echo(
            f"selfexp: phase {phase.index} (cycle {phase.cycle}, {phase.behavior}) {record.outcome} after "
            f"{len(pending['attempts'])} attempt(s), return {record.extra['final_return']:.1f}"
        )

    def _log(self, metrics: dict, manifest: dict) -> None:
        dashboard.log_metrics(self.logger, metrics, manifest["total_env_steps"])


class ContinualWorldMetrics(RunCallback):
    """The arm's Continual World metrics (selfexp.continual_world) into the run folder and the dashboard, once
    the run is finished."""

    def on_start(self, experiment: Experiment, manifest: dict) -> None:
        self.experiment = experiment

    def on_finished(self, manifest: dict) -> None:
        x = self.experiment
        metrics = continual_world.write_metrics(x.run_dir, seed=x.cfg.seed)
        x.echo(continual_world.metrics_table(metrics))
        if x.logger is not None:
            tasks = metrics["tasks"]
            rows = [
                [r["phase"], r["behavior"], *(r[t] for t in tasks)] for r in metrics["success_after_phase"]
            ]
            dashboard.log_table(x.logger, "continual_world_success", ["phase", "trained", *tasks], rows)


def default_callbacks(cfg: TrainConfig, run_dir: Path, env: RunEnvInfo, echo=print) -> list[RunCallback]:
    """The run callbacks of a run: the self monitor (monitor.self; off for transfer runs), and Continual World's
    metrics for a robot that reports task success."""
    out: list[RunCallback] = [SelfMonitor(cfg, run_dir, echo=echo)]
    if env.reports_success:
        out.append(ContinualWorldMetrics())
    return out


def experiment_for(
    cfg: TrainConfig, run_dir: str | Path, *, group: str | None = None, echo=print
) -> Experiment:
    """The experiment of a training command: a transfer run's plan with `source=`, else the curriculum's."""
    if cfg.source is None:
        plan_env = probe_env(cfg, cfg.curriculum.behaviors[0])
        plan = curriculum_plan(cfg)
    else:
        from selfexp.training.transfer_plan import read_source, transfer_plan

        source = read_source(cfg)
        plan_env = probe_env(cfg, source.transfers[0].target)
        plan = transfer_plan(cfg, source, plan_env.network_spec(cfg))
    return Experiment(cfg, run_dir, plan, plan_env, group=group, echo=echo)
