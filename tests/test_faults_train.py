"""Faults of the training app (issue 15, docs/reliability.md), each as a user meets it: the real app in a
subprocess, asserting the exit status, a one-line message without a traceback, and, where the command is
refused, that no file of the run changed."""

from __future__ import annotations

import hashlib
import json
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch

from selfexp import rundir
from selfexp.runlock import LOCK_FILE, active_writer
from tests.conftest import ROOT, app_env, run_app

# one small run for every test: 3 walk phases of the smoke profile, no dashboard
BASE = ("profile=smoke", "logger=none", "curriculum=walk_only", "profile.cycles=1")


def train(
    run: Path, *extra: str, check: bool = False, cwd: Path | None = None
) -> subprocess.CompletedProcess:
    return run_app(
        "launch/train.py", *BASE, *extra, f"hydra.run.dir={run}", cwd=cwd or run.parent, check=check
    )


def hashes(run: Path) -> dict[str, str]:
    """sha256 of every file of the run (the lock file included)."""
    return {
        str(p.relative_to(run)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in run.rglob("*")
        if p.is_file()
    }


def one_line_error(proc: subprocess.CompletedProcess) -> str:
    """The refusal: a non-zero exit and exactly one line on stderr, without a traceback."""
    assert proc.returncode != 0, proc.stdout[-2000:]
    assert "Traceback" not in proc.stderr + proc.stdout
    # (a refusal after training started follows the terminal's progress bars, which are not messages)
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip() and "%|" not in ln]
    assert len(lines) == 1, proc.stderr
    return lines[0]


@pytest.fixture(scope="module")
def finished(tmp_path_factory) -> Path:
    run = tmp_path_factory.mktemp("faults") / "run"
    train(run, check=True)
    return run


@pytest.fixture
def run_copy(finished, tmp_path) -> Path:
    """A private copy of the finished run that a test may damage."""
    dst = tmp_path / "run"
    shutil.copytree(finished, dst)
    return dst


# --------------------------------------------------------------------------------- one writer per run


def test_a_second_writer_is_refused_and_a_killed_writer_never_blocks_the_resume(tmp_path):
    run = tmp_path / "run"
    cmd = [sys.executable, str(ROOT / "launch/train.py"), *BASE, "profile.cycles=2", f"hydra.run.dir={run}"]
    first = subprocess.Popen(cmd, cwd=tmp_path, env=app_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        t0 = time.time()
        while active_writer(run) is None or not rundir.is_run_dir(run):
            assert first.poll() is None, first.stderr.read().decode()
            assert time.time() - t0 < 120, "the first job never took the lock"
            time.sleep(0.05)
        assert active_writer(run) == f"pid {first.pid} on host {socket.gethostname()}"
        # (the first job goes on writing its manifest and phases; the files it writes once must stay as they are)
        before = {k: hashes(run)[k] for k in (rundir.CONFIG_FILE, LOCK_FILE)}
        second = train(run, "profile.cycles=2")
        line = one_line_error(second)
        assert (
            f"another training job is writing this run (pid {first.pid} on host {socket.gethostname()})"
            in line
        )
        assert str(run) in line
        assert {k: hashes(run)[k] for k in before} == before
    finally:
        first.send_signal(signal.SIGKILL)
        first.communicate(timeout=60)
    # the kernel dropped the dead job's lock: nobody writes, and the same command resumes
    assert active_writer(run) is None
    assert (run / LOCK_FILE).is_file()
    again = train(run, "profile.cycles=2", check=True)
    assert "another training job" not in again.stderr
    m = rundir.read_manifest(run)
    assert m["status"] == "finished" and [p["index"] for p in m["phases"]] == list(range(6))


# --------------------------------------------------------------------------------- refused commands


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ("network.width=64", "network differs (width: saved 150 vs requested 64)"),
        ("robot=hexapod", "was trained on robot 'quadruped', not 'hexapod'"),
        ("seed=1", "seed 0, not walk_only"),
        (
            "profile.max_episode_steps=50",
            "settings differ from the run's (profile.max_episode_steps: run 40, now 50)",
        ),
        ("profile.num_envs=8", "profile.num_envs: run 4, now 8"),
        ("sac.carry=actor_critic", "sac.carry: run 'actor', now 'actor_critic'"),
        ("behaviors.walk.weights.alive=2", "behaviors.walk.weights.alive: run 0.5, now 2.0"),
        ("profile=demo", "profile.name: run 'smoke', now 'demo'"),
        ("seeding=authors", "seeding: run 'sequence', now 'authors'"),
        ("+profile.cycle=1", "profile.cycle: profile has no key 'cycle' (did you mean profile.cycles?)"),
        ("sac.actor_lr=-0.001", "sac.actor_lr=-0.001: must be a finite number > 0"),
        ("seed=-1", "seed=-1: must be >= 0 and < 2**32"),
    ],
)
def test_a_refused_command_leaves_every_file_of_the_run_byte_identical(run_copy, override, message):
    before = hashes(run_copy)
    proc = train(run_copy, *override.split())
    assert message in one_line_error(proc)
    assert hashes(run_copy) == before


def test_a_resume_records_the_settings_it_was_allowed_to_change(run_copy):
    config = (run_copy / rundir.CONFIG_FILE).read_bytes()
    proc = train(run_copy, "profile.cycles=2", "logger=csv", "profile.log_every=80", check=True)
    assert f"resuming {run_copy} at phase 3/6" in proc.stdout
    m = rundir.read_manifest(run_copy)
    assert m["status"] == "finished" and len(m["phases"]) == 6
    (record,) = m["accepted_changes"]
    assert record["next_phase"] == 3
    assert record["changes"] == {
        "logger.backend": ["none", "csv"],
        "profile.cycles": [1, 2],
        "profile.log_every": [160, 80],
    }
    # the run's own config copy is written once; Hydra writes no per-invocation copy into the run
    assert (run_copy / rundir.CONFIG_FILE).read_bytes() == config
    assert not (run_copy / ".hydra").exists()
    # the same command again changes nothing more
    train(run_copy, "profile.cycles=2", "logger=csv", "profile.log_every=80", check=True)
    assert len(rundir.read_manifest(run_copy)["accepted_changes"]) == 1


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ("+profile.cycle=1", "profile.cycle: profile has no key 'cycle'"),
        ("+behaviors.walk.weight.alive=1", "behaviors.walk.weight: behaviors.walk has no key 'weight'"),
        ("+sedd=3", "sedd: the config has no key 'sedd' (did you mean seed?)"),
        ("seed=4294967296", "seed=4294967296: must be >= 0 and < 2**32"),
        ("sac.critic_lr=0", "sac.critic_lr=0.0: must be a finite number > 0"),
        ("sac.gamma=1.5", "sac.gamma=1.5: must be a finite number > 0 and <= 1"),
        ("sac.target_tau=0", "sac.target_tau=0.0: must be a finite number > 0 and <= 1"),
        ("sac.grad_clip=-1", "sac.grad_clip=-1.0: must be a finite number >= 0"),
        ("profile.warmup_steps=-5", "profile.warmup_steps=-5: must be >= 0"),
        ("profile.log_every=0", "profile.log_every=0: must be >= 1"),
        ("plateau.pass_return=nan", "plateau.pass_return=nan: must be a number"),
        ("plateau.rel_change=-0.1", "plateau.rel_change=-0.1: must be a finite number >= 0"),
        (
            "+plateau.pass_return_by_behavior.wlak=3",
            "plateau.pass_return_by_behavior: no behaviour named wlak",
        ),
        ("robot.reset_noise_scale=-1", "robot.reset_noise_scale=-1.0: must be a finite number >= 0"),
        ("behaviors.wiggle.streak_cap_s=0", "behaviors.wiggle.streak_cap_s=0.0: must be a finite number > 0"),
        ("behaviors.walk.weights.alive=nan", "behaviors.walk.weights.alive=nan: must be a number"),
        ("device=tpu", "device='tpu': not a torch device"),
        ("device=cuda:99", "device='cuda:99': "),
    ],
)
def test_a_bad_value_is_refused_before_any_file_is_written(tmp_path, override, message):
    run = tmp_path / "fresh"
    line = one_line_error(train(run, override))
    assert message in line
    assert not run.exists(), sorted(p.name for p in run.rglob("*"))


@pytest.mark.skipif(torch.cuda.is_available(), reason="this machine has a GPU")
def test_cuda_on_a_machine_without_a_gpu_is_one_line(tmp_path):
    line = one_line_error(train(tmp_path / "fresh", "device=cuda"))
    assert "device='cuda': no CUDA GPU is visible to torch on this machine; use device=cpu" in line
    assert not (tmp_path / "fresh").exists()


# --------------------------------------------------------------------------------- damaged run directories


@pytest.mark.parametrize(
    ("damage", "message"),
    [
        ("truncate", "manifest.json: corrupt JSON"),
        ("network", "manifest.json: manifest is missing key 'network'"),
        ("phases", "manifest.json: manifest is missing key 'phases'"),
        ("attempts", "manifest.json: manifest phases[1] is missing key 'attempts'"),
        ("seed", "manifest.json: manifest key 'seed' should be int, not str"),
    ],
)
def test_a_damaged_manifest_is_one_line_and_changes_nothing(run_copy, damage, message):
    path = run_copy / rundir.MANIFEST
    m = json.loads(path.read_text())
    if damage == "truncate":
        path.write_text(path.read_text()[:200])
    else:
        if damage == "attempts":
            del m["phases"][1]["attempts"]
        elif damage == "seed":
            m["seed"] = "0"
        else:
            del m[damage]
        path.write_text(json.dumps(m))
    before = hashes(run_copy)
    line = one_line_error(train(run_copy, "profile.cycles=2"))
    assert message in line and str(path) in line
    assert hashes(run_copy) == before


def test_a_corrupt_incoming_checkpoint_is_one_line_and_changes_nothing(run_copy):
    incoming = rundir.read_manifest(run_copy)["incoming"]
    actor = run_copy / incoming / rundir.ACTOR_FILE
    actor.write_bytes(actor.read_bytes()[:100])
    before = hashes(run_copy)
    line = one_line_error(train(run_copy, "profile.cycles=2"))
    assert f"cannot resume: the next phase starts from {incoming}, and {actor}: corrupt checkpoint" in line
    assert hashes(run_copy) == before


def test_leftover_temporary_manifests_are_removed_on_resume(run_copy):
    leftover = run_copy / ".manifest.json.0badc0de.tmp"
    leftover.write_text('{"half": ')
    train(run_copy, "profile.cycles=2", check=True)
    assert not leftover.exists()
    assert not [p.name for p in run_copy.iterdir() if p.name.endswith(".tmp")]


def test_disk_full_during_a_checkpoint_write_is_one_line_and_the_run_resumes(tmp_path):
    run = tmp_path / "run"
    # the first checkpoint write finds the disk full: safetensors raises its own error type, not OSError (the
    # same for every writer on a real full disk: tests/test_faults_disk.py, where a tmpfs can be mounted)
    script = (
        "import runpy, sys, safetensors.torch\n"
        "from safetensors import SafetensorError\n"
        "def full(*a, **k):\n"
        "    raise SafetensorError('Error while serializing: I/O error: No space left on device (os error 28)')\n"
        "safetensors.torch.save_file = full\n"
        f"sys.argv = [{str(ROOT / 'launch/train.py')!r}, *sys.argv[1:]]\n"
        "runpy.run_path(sys.argv[0], run_name='__main__')\n"
    )
    proc = subprocess.run(
        [sys.executable, "-c", script, *BASE, f"hydra.run.dir={run}"],
        cwd=tmp_path,
        env=app_env(),
        capture_output=True,
        text=True,
        timeout=300,
    )
    line = one_line_error(proc)
    assert (
        f"{run}/phases/p000_c00_walk_a0: disk full while writing the checkpoint's actor.safetensors "
        "(it needs about 653.6 KiB, " in line
    )
    assert "B free); the manifest is intact: free some space and rerun the same command to resume" in line
    assert not [p.name for p in (run / rundir.PHASES_DIR).iterdir()]  # no half-written folder
    assert rundir.read_manifest(run)["next_phase"] == 0
    train(run, check=True)
    assert rundir.read_manifest(run)["status"] == "finished"


def test_a_read_only_run_directory_is_one_line(run_copy):
    if shutil.which("unshare") is None:
        pytest.skip("needs util-linux unshare for a read-only bind mount")
    probe = subprocess.run(["unshare", "-rm", "true"], capture_output=True)
    if probe.returncode != 0:
        pytest.skip("user namespaces are not available here")
    before = hashes(run_copy)
    args = [*BASE, "profile.cycles=2", f"hydra.run.dir={run_copy}"]
    inner = " ".join(f"'{a}'" for a in [sys.executable, str(ROOT / "launch/train.py"), *args])
    # root ignores file modes, so the run directory is made read-only by a read-only bind mount of it
    sh = f"mount --bind '{run_copy}' '{run_copy}' && mount -o remount,ro,bind '{run_copy}' && exec {inner}"
    proc = subprocess.run(
        ["unshare", "-rm", "sh", "-c", sh],
        cwd=run_copy.parent,
        env=app_env(),
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert f"{run_copy}: the run directory is not writable (Read-only file system)" in one_line_error(proc)
    assert hashes(run_copy) == before
