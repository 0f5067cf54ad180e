"""The replay app behind hardware_replay/play.py: `main(cfg)` (or `run` with dataclasses) returns the exit code."""

from __future__ import annotations

import logging
import sys

from omegaconf import DictConfig, OmegaConf

from selfexp.hardware.bus import SerialBus, ServoBus, SimulatedBus
from selfexp.hardware.calibration import Calibration, bundled_calibration_path, load_calibration
from selfexp.hardware.config import Mode, ReplayAppConfig, unknown_keys
from selfexp.hardware.errors import HardwareError
from selfexp.hardware.replay import LiveLine, StreamOptions, plan, stream, summary
from selfexp.hardware.sim import chain_for_calibration
from selfexp.hardware.stopping import DeferredStop
from selfexp.hardware.tape import bundled_tape_path, load_tape

log = logging.getLogger("selfexp.hardware")

# exit codes: the replay completed / stopped part-way (fault, Ctrl-C) / refused before anything moved /
# Ctrl-C before streaming began or during a recording (as the training app)
OK, STOPPED, REFUSED, INTERRUPTED = 0, 1, 2, 130


def open_bus(cfg: ReplayAppConfig, calibration: Calibration) -> ServoBus:
    """The serial bus on `cfg.port`, or the simulated servo chain when the port is empty."""
    if cfg.port:
        return SerialBus(cfg.port, cfg.baud, cfg.bus.timeout_s, cfg.bus.retries)
    chain = chain_for_calibration(calibration, cfg.sim.start_offset_counts, cfg.sim.seed)
    return SimulatedBus(chain, cfg.bus.timeout_s, cfg.bus.retries)


def play(cfg: ReplayAppConfig) -> int:
    """Validate tape and calibration, pre-flight the whole tape, then stream it; returns the exit code."""
    try:
        tape = load_tape(cfg.tape or bundled_tape_path())
        calibration = load_calibration(cfg.calibration or bundled_calibration_path())
        rate_hz = cfg.rate_hz if cfg.rate_hz is not None else 1.0 / tape.dt
        move_time_ms = cfg.move_time_ms if cfg.move_time_ms is not None else round(1000.0 / rate_hz)
        options = StreamOptions(rate_hz, move_time_ms, cfg.sync, cfg.wait_feedback, cfg.ramp_s)
        counts, report = plan(tape, calibration, cfg.safety)
    except (HardwareError, ValueError) as exc:
        log.error(f"refused: {exc}")
        return REFUSED
    log.info(
        f"tape {tape.source}: {tape.num_frames} frames x {len(tape.joint_names)} joints "
        f"({tape.duration_s:.1f} s recorded, robot {tape.meta.get('robot')}); calibration {calibration.source}"
    )
    if not report.ok:
        for line in report.lines():
            log.warning(f"pre-flight: {line}")
        if report.clamped_frames == 0:
            log.error(
                f"refused: {len(report.violations)} limit violation(s) in the tape (listed above); nothing was sent. "
                "Fix the tape or calibration, or pass safety.on_violation=clamp"
            )
            return REFUSED
        log.warning(
            f"pre-flight: clamped {report.clamped_frames} of {report.num_frames} frames to the limits"
        )
    else:
        log.info(f"pre-flight: all {tape.num_frames} frames inside every window and step bound")
    # from here until torque off has been flushed, SIGINT and SIGTERM only ask for a stop between frames
    with DeferredStop() as stop:
        try:
            bus = open_bus(cfg, calibration)
        except HardwareError as exc:
            log.error(f"refused: {exc}")
            return REFUSED
        log.info(
            f"bus {bus.port}: {len(calibration.servos)} servos, {rate_hz:g} Hz, move time {move_time_ms} ms"
        )
        with bus:
            result = stream(
                bus,
                calibration,
                counts,
                options,
                cfg.safety,
                cfg.feedback,
                log=log.info,
                live=LiveLine(sys.stdout, enabled=cfg.live),
                stop=stop,
            )
    result.clamped_frames = report.clamped_frames
    (log.info if result.completed else log.error)(summary(result, calibration))
    if result.completed:
        return OK
    return REFUSED if result.commands_sent == 0 else STOPPED


def record(cfg: ReplayAppConfig) -> int:
    """Record a tape from a checkpoint; returns the exit code."""
    # imported here: recording needs torch and the simulator, playing does not
    from selfexp.hardware import record as rec

    try:
        rec.record(cfg.record, cfg.tape, calibration=cfg.calibration, safety=cfg.safety, log=log.info)
    except (HardwareError, ValueError, FileNotFoundError) as exc:
        log.error(f"refused: {exc}")
        return REFUSED
    return OK


def to_replay_config(cfg: DictConfig) -> ReplayAppConfig:
    """The composed config as dataclasses; ValueError (one line) for a key the schema lacks or a bad value."""
    extra = unknown_keys(cfg, ReplayAppConfig)
    if extra:
        shown = ", ".join(f"+{k}={OmegaConf.select(cfg, k)}" for k in extra)
        raise ValueError(f"{shown}: not a key of the replay app (its keys are in conf/replay.yaml)")
    try:
        out = OmegaConf.to_object(cfg)
    except Exception as exc:  # omegaconf wraps the schema's ValueError in its own error type
        raise ValueError(str(exc).strip().splitlines()[0]) from None
    assert isinstance(out, ReplayAppConfig)
    return out


def main(cfg: DictConfig) -> int:
    """hardware_replay/play.py's body: check every key and value, then run; returns the exit code."""
    try:
        config = to_replay_config(cfg)
    except ValueError as exc:
        log.error(f"refused: {exc}")
        return REFUSED
    try:
        return run(config)
    except KeyboardInterrupt:
        # outside streaming (which defers the signal until torque off): loading, pre-flight or a recording
        log.error("interrupted (Ctrl-C): nothing was sent to the servos and no tape was written")
        return INTERRUPTED


def discard_log_folder() -> None:
    """Remove the log folder Hydra made for this command (a refused one), unless it existed before."""
    from hydra.core.hydra_config import HydraConfig

    from selfexp import leftovers

    hc = HydraConfig.get()
    leftovers.discard(hc.runtime.output_dir, f"{hc.job.name}.log")


def run(cfg: ReplayAppConfig) -> int:
    """Run the app in the configured mode and return the process exit code."""
    return record(cfg) if cfg.mode == Mode.record else play(cfg)
