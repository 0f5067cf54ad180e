"""How many cores a job takes: the affinity mask, the cgroup quota, what other processes leave free."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from selfexp import cores


def test_cgroup_quota_is_read_from_v2_and_v1_files(tmp_path):
    v2 = tmp_path / "v2"
    v2.mkdir()
    (v2 / "cpu.max").write_text("150000 100000\n")
    assert cores.quota_cores(v2) == pytest.approx(1.5)
    (v2 / "cpu.max").write_text("max 100000\n")
    assert cores.quota_cores(v2) is None
    v1 = tmp_path / "v1"
    (v1 / "cpu").mkdir(parents=True)
    (v1 / "cpu" / "cpu.cfs_quota_us").write_text("50000\n")
    (v1 / "cpu" / "cpu.cfs_period_us").write_text("100000\n")
    assert cores.quota_cores(v1) == pytest.approx(0.5)
    (v1 / "cpu" / "cpu.cfs_quota_us").write_text("-1\n")
    assert cores.quota_cores(v1) is None
    assert cores.quota_cores(tmp_path / "absent") is None


def test_a_quota_cuts_the_allowed_cores(monkeypatch):
    monkeypatch.setattr(cores, "affinity_cores", lambda: [0, 1, 2, 3])
    monkeypatch.setattr(cores, "quota_cores", lambda: 1.5)
    assert cores.allowed_cores() == 2
    monkeypatch.setattr(cores, "quota_cores", lambda: 0.25)
    assert cores.allowed_cores() == 1


def test_learner_threads_follow_the_request_then_the_launcher_then_the_free_cores(monkeypatch):
    monkeypatch.setattr(cores, "allowed_cores", lambda: 4)
    monkeypatch.setattr(cores, "free_cores", lambda: 1.2)
    monkeypatch.setenv("OMP_NUM_THREADS", "3")
    assert cores.learner_threads(2) == 2
    assert cores.learner_threads(0) == 3
    monkeypatch.delenv("OMP_NUM_THREADS")
    assert cores.learner_threads(0) == 1
    monkeypatch.setattr(cores, "free_cores", lambda: 3.6)
    assert cores.learner_threads(0) == 4
    monkeypatch.setattr(cores, "free_cores", lambda: 0.0)
    assert cores.learner_threads(0) == 1


@pytest.mark.skipif(not os.path.exists("/proc/stat"), reason="needs Linux /proc/stat")
def test_cores_busy_in_other_processes_are_not_counted_free():
    n = len(cores.affinity_cores())
    spin = "import time\nt = time.time() + 5\nwhile time.time() < t: pass\n"
    busy = [subprocess.Popen([sys.executable, "-c", spin]) for _ in range(n)]
    try:
        free = cores.free_cores(sample_s=0.5)
    finally:
        for p in busy:
            p.kill()
            p.wait()
    assert free is not None and free < 0.5 * n


def _wait_policy_in_a_fresh_process(env: dict) -> str:
    code = "import selfexp.config, os; print(os.environ['OMP_WAIT_POLICY'])"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True)
    return out.stdout.strip()


def test_the_apps_make_openmp_threads_sleep_rather_than_spin():
    env = {k: v for k, v in os.environ.items() if k != "OMP_WAIT_POLICY"}
    assert _wait_policy_in_a_fresh_process(env) == "PASSIVE"
    # a user's own choice stands
    assert _wait_policy_in_a_fresh_process({**env, "OMP_WAIT_POLICY": "ACTIVE"}) == "ACTIVE"
