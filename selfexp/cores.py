"""How many cores a job may use: its CPU affinity mask, its cgroup's CPU quota, and what other processes leave free.

torch sizes its thread pool from the affinity mask only; on a machine shared with other CPU-heavy jobs that
oversubscribes the cores, and threads that wait at every parallel region for a descheduled partner make a
job many times slower than its share (docs/performance_notes.md). The training app therefore picks the
learner's threads itself at every phase (the physics takes at most as many), and `selfexp/__init__.py` makes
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


def _cpu_times(cpus: list[int]) -> tuple[float, float]:
    """(idle, total) jiffies summed over the given CPUs, from /proc/stat."""
    idle = total = 0.0
    wanted = {f"cpu{c}" for c in cpus}
    with open("/proc/stat") as f:
        for line in f:
            name, *fields = line.split()
            if name in wanted:
                values = [float(v) for v in fields[:8]]
                idle += values[3] + values[4]  # idle + iowait
                total += sum(values)
    return idle, total


def free_cores(sample_s: float = 0.2) -> float | None:
    """How many of our CPUs other processes left idle over `sample_s` seconds (None where /proc/stat is absent).

    Call it while this process is idle itself (e.g. between phases), so the busy time is other jobs'.
    """
    cpus = affinity_cores()
    try:
        i0, t0 = _cpu_times(cpus)
        time.sleep(sample_s)
        i1, t1 = _cpu_times(cpus)
    except OSError:
        return None
    if t1 <= t0:
        return None
    return len(cpus) * (i1 - i0) / (t1 - t0)


def learner_threads(requested: int = 0) -> int:
    """Threads for the learner: `requested` if > 0, OMP_NUM_THREADS if set (a launcher's share), else the
    allowed cores cut to those other processes leave free (at least one)."""
    if requested > 0:
        return requested
    env = os.environ.get("OMP_NUM_THREADS", "")
    if env.isdigit() and int(env) > 0:
        return int(env)
    n = allowed_cores()
    free = free_cores()
    if free is not None:
        # a core counts as free when at least half of it is idle
        n = min(n, max(1, math.floor(free + 0.5)))
    return n
