"""Run an app with its disk filled just before one chosen write (a test helper, not a test module).

    python tests/diskfull.py FILLER PATTERN[#N] APP [ARGS...]

Before the N-th (default first) write of a file whose name matches PATTERN (fnmatch: `actor.safetensors`,
`*.png`), FILLER, a file on the small tmpfs the test mounted, grows until the disk is full; the real writer then
meets the real error of its library (safetensors' SafetensorError, numpy's and Python's OSError). PATTERN
`wandb` fills the disk before the app's first dashboard call instead. The test removes FILLER to give the space
back, and reruns the command.
"""

from __future__ import annotations

import errno
import fnmatch
import os
import runpy
import sys
from contextlib import contextmanager
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def fill(filler: Path) -> None:
    """Write to `filler` until the file system has no byte left."""
    with open(filler, "ab", buffering=0) as fh:
        for chunk in (2**20, 2**12, 1):
            try:
                while True:
                    fh.write(b"\0" * chunk)
            except OSError as exc:
                if exc.errno != errno.ENOSPC:
                    raise


def main() -> None:
    filler, target, app, *args = sys.argv[1:]
    pattern, _, nth = target.partition("#")
    left = [int(nth or 1)]

    def before_write(name: str) -> None:
        if fnmatch.fnmatch(name, pattern):
            left[0] -= 1
            if left[0] == 0:
                fill(Path(filler))

    sys.path.insert(0, str(REPO))
    from selfexp import dashboard, io, monitor

    if pattern == "wandb":
        real_log = dashboard.log_metrics

        def log_metrics(logger, metrics, step):
            before_write("wandb")
            return real_log(logger, metrics, step)

        dashboard.log_metrics = log_metrics
    else:
        real_atomic, real_append = io.atomic_path, monitor.append_line

        @contextmanager
        def atomic_path(path, *a, **k):
            before_write(Path(path).name)
            with real_atomic(path, *a, **k) as tmp:
                yield tmp

        def append_line(path, line):
            before_write(Path(path).name)
            return real_append(path, line)

        io.atomic_path, monitor.append_line = atomic_path, append_line
    sys.argv = [str(REPO / app), *args]
    os.environ.setdefault("PYTHONPATH", str(REPO))
    runpy.run_path(sys.argv[0], run_name="__main__")


if __name__ == "__main__":
    main()
