"""How many cores a job may use: its CPU affinity mask, its cgroup's CPU quota, and what other processes leave free.

torch sizes its thread pool from the affinity mask only; on a machine shared with other CPU-heavy jobs that
oversubscribes the cores, and threads that wait at every parallel region for a descheduled partner make a
job many times slower than its share (docs/performance_notes.md). The training app therefore picks the
learner's threads itself before every phase, no more than the update can use (the physics takes at most as
many), follows what other processes use while the phase runs (`ThreadShare`), and `selfexp/__init__.py` makes
OpenMP's idle threads sleep instead of spin (`OMP_WAIT_POLICY=PASSIVE`, unless the user set it).
"""

from __future__ import annotations

import math
import os
import time
from pathlib import Path


def affinity_cores() -> list[int]:
    """The CPUs this process may run on (Linux affinity mask; all CPUs elsewhere)."""
    try:
        return sorted(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return list(range(os.cpu_count() or 1))


def quota_cores(root: str | os.PathLike = "/sys/fs/cgroup") -> float | None:
    """The cgroup's CPU quota in cores (cgroup v2 `cpu.max` or v1 `cpu.cfs_quota_us`), None when unlimited."""
    root = Path(root)
    try:
        text = (root / "cpu.max").read_text().split()
        if text and text[0] != "max":
            return float(text[0]) / float(text[1])
        if text:
            return None
    except (OSError, ValueError, IndexError):
        pass
    try:
        quota = int((root / "cpu" / "cpu.cfs_quota_us").read_text())
        period = int((root / "cpu" / "cpu.cfs_period_us").read_text())
        return quota / period if quota > 0 and period > 0 else None
    except (OSError, ValueError):
        return None


def allowed_cores() -> int:
    """Cores this job may use at most: the affinity mask, cut to the cgroup quota (rounded up)."""
    n = len(affinity_cores())
    quota = quota_cores()
    if quota is not None:
        n = min(n, max(1, math.ceil(quota - 1e-9)))
    return max(1, n)


# a learner thread beyond the first pays only for updates with enough matrix work in each layer: batch x width²
# multiply-adds of one layer's product. Below this (the demo: batch 256 x 150², 5.8M) a second thread gains little
# for a job alone and costs a lot beside another, and one thread keeps a run's float sums, so its returns, the same
# whatever else the machine runs (docs/benchmarks.md, "The learner's threads at the demo's update size")
MACS_PER_LEARNER_THREAD = 2**23
# how often a running phase looks again at what other processes use (seconds), and how many looks in a row must
# agree before the thread count changes (so a pause of a few seconds in another job changes nothing)
SHARE_INTERVAL_S = 5.0
SHARE_AGREEING_LOOKS = 2


def useful_learner_threads(batch_size: int, width: int) -> int:
    """How many learner threads an update of this size can use (at least one)."""
    return max(1, (batch_size * width * width) // MACS_PER_LEARNER_THREAD)


def _cpu_times(cpus: list[int]) -> tuple[float, float]:
    """(idle, total) jiffies summed over the given CPUs, from /proc/stat; time stolen by the hypervisor counts as
    neither (it is nobody's work on this machine)."""
    idle = total = 0.0
    wanted = {f"cpu{c}" for c in cpus}
    with open("/proc/stat") as f:
        for line in f:
            name, *fields = line.split()
            if name in wanted:
                values = [float(v) for v in fields[:7]]  # user nice system idle iowait irq softirq
                idle += values[3] + values[4]  # idle + iowait
                total += sum(values)
    return idle, total


def _process_jiffies(pid: int | str) -> float:
    """utime + stime of one process, all its threads (clock ticks; 0 once it has gone)."""
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return 0.0
    fields = text[text.rindex(")") + 2 :].split()  # after "pid (comm) "
    return float(fields[11]) + float(fields[12])


def descendants(pid: int) -> list[int]:
    """This process's children, their children and so on (from /proc/<pid>/task/<tid>/children)."""
    found, todo = [], [pid]
    while todo:
        p = todo.pop()
        for children in Path(f"/proc/{p}/task").glob("*/children"):
            try:
                kids = [int(k) for k in children.read_text().split()]
            except OSError:
                continue
            found += kids
            todo += kids
    return found


def own_jiffies() -> float:
    """CPU time of this job: this process and every process it started (the monitor's worker, W&B's service)."""
    pid = os.getpid()
    return sum(_process_jiffies(p) for p in [pid, *descendants(pid)])


def _sample(cpus: list[int]) -> tuple[float, float, float]:
    idle, total = _cpu_times(cpus)
    return idle, total, own_jiffies()


def _others_cores(a: tuple[float, float, float], b: tuple[float, float, float], ncpu: int) -> float | None:
    """Cores that processes outside this job kept busy between two samples."""
    idle, total, own = (y - x for x, y in zip(a, b, strict=True))
    if total <= 0:
        return None
    busy_others = max(0.0, total - idle - own)
    return ncpu * busy_others / total


def free_cores(sample_s: float = 0.2) -> float | None:
    """How many of our CPUs processes outside this job left idle over `sample_s` seconds (None where /proc/stat
    is absent). This job's own busy time (its threads and child processes) counts as free."""
    cpus = affinity_cores()
    try:
        a = _sample(cpus)
        time.sleep(sample_s)
        b = _sample(cpus)
    except OSError:
        return None
    others = _others_cores(a, b, len(cpus))
    return None if others is None else max(0.0, len(cpus) - others)


def _threads_for(free: float | None, most: int) -> int:
    """A core counts as free when at least half of it is idle; at least one thread, at most `most`."""
    if free is None:
        return most
    return max(1, min(most, math.floor(free + 0.5)))


class ThreadShare:
    """The learner's threads while a phase runs: every `interval_s` it looks at what processes outside this job
    used since its last look, and after `agreeing` looks in a row that call for another count it says so.

    Two jobs that start together both see free cores at first; a few seconds later each sees the other busy and
    takes its share, and when one ends the other takes the cores back. A fixed count (profile.threads, a
    launcher's OMP_NUM_THREADS) never changes."""

    def __init__(
        self,
        current: int,
        most: int,
        adaptive: bool = True,
        interval_s: float = SHARE_INTERVAL_S,
        agreeing: int = SHARE_AGREEING_LOOKS,
        clock=time.monotonic,
    ):
        self.current, self.most = current, max(1, most)
        self.adaptive = adaptive and os.path.exists("/proc/stat")
        self.interval_s, self.agreeing, self._clock = interval_s, agreeing, clock
        self._cpus = affinity_cores()
        self._votes: list[int] = []
        self._last_t = clock()
        self._last = self._safe_sample()
        self.others: float | None = None

    def _safe_sample(self) -> tuple[float, float, float] | None:
        try:
            return _sample(self._cpus) if self.adaptive else None
        except OSError:
            return None

    def poll(self) -> int | None:
        """The new thread count when it should change now, else None (cheap between looks)."""
        if not self.adaptive or self._clock() - self._last_t < self.interval_s:
            return None
        now = self._safe_sample()
        prev, self._last, self._last_t = self._last, now, self._clock()
        if prev is None or now is None:
            return None
        self.others = _others_cores(prev, now, len(self._cpus))
        free = None if self.others is None else max(0.0, len(self._cpus) - self.others)
        want = _threads_for(free, self.most)
        self._votes = [*self._votes, want][-self.agreeing :]
        if want != self.current and len(self._votes) == self.agreeing and len(set(self._votes)) == 1:
            self.current = want
            return want
        return None


def fixed_threads(requested: int = 0) -> int | None:
    """A thread count the user or a launcher fixed: `requested` if > 0, else OMP_NUM_THREADS if set, else None."""
    if requested > 0:
        return requested
    env = os.environ.get("OMP_NUM_THREADS", "")
    if env.isdigit() and int(env) > 0:
        return int(env)
    return None


def most_learner_threads(useful: int | None = None) -> int:
    """The most learner threads this job takes: the cores it may use, cut to the `useful` threads of its update."""
    return allowed_cores() if useful is None else min(allowed_cores(), max(1, useful))


def learner_threads(requested: int = 0, useful: int | None = None) -> int:
    """Threads for the learner: `requested` if > 0, OMP_NUM_THREADS if set (a launcher's share), else the
    allowed cores cut to those other processes leave free and to the `useful` threads of the update (at least
    one)."""
    fixed = fixed_threads(requested)
    if fixed is not None:
        return fixed
    return _threads_for(free_cores(), most_learner_threads(useful))
