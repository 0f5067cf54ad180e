"""How many cores a job takes: the affinity mask, the cgroup quota, what other processes leave free."""

from __future__ import annotations

import os
import subprocess
import sys
import time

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


SPIN = "import time\nt = time.time() + {s}\nwhile time.time() < t: pass\n"
needs_proc = pytest.mark.skipif(not os.path.exists("/proc/stat"), reason="needs Linux /proc/stat")


def _spin_outside_this_job(seconds: float) -> int:
    """A busy process that is not this one's descendant (its parent shell exits at once): another user's job."""
    code = SPIN.format(s=seconds)
    out = subprocess.run(
        ["sh", "-c", f'{sys.executable} -c "$0" >/dev/null 2>&1 & echo $!', code],
        capture_output=True,
        text=True,
    )
    return int(out.stdout.strip())


@needs_proc
def test_cores_busy_in_other_processes_are_not_counted_free():
    n = len(cores.affinity_cores())
    busy = [_spin_outside_this_job(5) for _ in range(n)]
    try:
        assert all(pid not in cores.descendants(os.getpid()) for pid in busy)
        free = cores.free_cores(sample_s=0.5)
    finally:
        for pid in busy:
            os.kill(pid, 9)
    assert free is not None and free < 0.5 * n


@needs_proc
def test_this_jobs_own_child_processes_count_as_its_own_work():
    # the run's monitor worker and W&B's service are children of the training process: they are not "others"
    child = subprocess.Popen([sys.executable, "-c", SPIN.format(s=1.5)])
    try:
        assert child.pid in cores.descendants(os.getpid())
        before = cores.own_jiffies()
        child_before = cores._process_jiffies(child.pid)
        time.sleep(1.0)
        grown, child_grown = cores.own_jiffies() - before, cores._process_jiffies(child.pid) - child_before
    finally:
        child.kill()
        child.wait()
    assert child_grown > 0 and grown >= child_grown


def test_the_update_size_sets_how_many_learner_threads_pay():
    # the demo's 2 x 150 networks at batch 256: one thread; width 256 or batch 1024: a second thread pays
    assert cores.useful_learner_threads(256, 150) == 1
    assert cores.useful_learner_threads(256, 256) == 2
    assert cores.useful_learner_threads(1024, 150) == 2
    assert cores.useful_learner_threads(32768, 256) > 16


def test_learner_threads_are_cut_to_what_the_update_can_use(monkeypatch):
    monkeypatch.delenv("OMP_NUM_THREADS", raising=False)
    monkeypatch.setattr(cores, "allowed_cores", lambda: 4)
    monkeypatch.setattr(cores, "free_cores", lambda: 4.0)
    assert cores.learner_threads(0, useful=1) == 1
    assert cores.learner_threads(0, useful=3) == 3
    assert cores.learner_threads(2, useful=1) == 2  # a count the user asked for stands


class _FakeMachine:
    """/proc/stat and this job's CPU time as ThreadShare sees them: `others` cores busy outside the job."""

    def __init__(self, ncpu: int = 2):
        self.ncpu, self.t, self.idle, self.total, self.own = ncpu, 0.0, 0.0, 0.0, 0.0

    def run(self, seconds: float, others: float, own: float) -> None:
        hz = 100.0
        self.t += seconds
        self.total += self.ncpu * seconds * hz
        self.own += own * seconds * hz
        self.idle += max(0.0, self.ncpu - others - own) * seconds * hz

    def sample(self, cpus):
        return self.idle, self.total, self.own

    def looks(self, share: cores.ThreadShare, others: list[float], own) -> list[int | None]:
        """What the share says after each 5 s stretch with others[i] cores busy outside the job."""
        out = []
        for o in others:
            self.run(5.0, others=o, own=own(o))
            out.append(share.poll())
        return out


@pytest.fixture
def machine(monkeypatch) -> _FakeMachine:
    m = _FakeMachine(2)
    monkeypatch.setattr(cores, "_sample", m.sample)
    monkeypatch.setattr(cores, "affinity_cores", lambda: [0, 1])
    return m


def test_a_running_phase_takes_its_share_when_another_job_starts_and_the_cores_back_when_it_ends(machine):
    share = cores.ThreadShare(2, most=2, clock=lambda: machine.t)
    # another job on one core from the 4th look to the 7th
    changes = machine.looks(share, [0.0] * 3 + [1.0] * 4 + [0.0] * 4, own=lambda o: 2.0 - o)
    # two looks in a row must agree: one thread from the 5th look on, two again from the 9th
    assert changes == [None, None, None, None, 1, None, None, None, 2, None, None]
    assert share.current == 2


def test_a_short_pause_of_the_other_job_changes_nothing(machine):
    share = cores.ThreadShare(1, most=2, clock=lambda: machine.t)
    polls = machine.looks(share, [1.0, 1.0, 0.0, 1.0, 1.0], own=lambda o: 1.0)
    assert polls == [None] * 5 and share.current == 1
    # between looks it costs nothing: no sample is taken before the interval has passed
    machine.t += 1.0
    assert share.poll() is None


def test_a_fixed_thread_count_never_changes(machine):
    share = cores.ThreadShare(2, most=2, adaptive=False, clock=lambda: machine.t)
    assert machine.looks(share, [1.5] * 4, own=lambda o: 0.5) == [None] * 4


def _wait_policy_in_a_fresh_process(env: dict) -> str:
    code = "import selfexp.config, os; print(os.environ['OMP_WAIT_POLICY'])"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True)
    return out.stdout.strip()


def test_the_apps_make_openmp_threads_sleep_rather_than_spin():
    env = {k: v for k, v in os.environ.items() if k != "OMP_WAIT_POLICY"}
    assert _wait_policy_in_a_fresh_process(env) == "PASSIVE"
    # a user's own choice stands
    assert _wait_policy_in_a_fresh_process({**env, "OMP_WAIT_POLICY": "ACTIVE"}) == "ACTIVE"
