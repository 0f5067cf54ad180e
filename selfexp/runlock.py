"""One writer per run directory: an OS lock on `<run>/.lock`, held for the training job's life.

The lock is `fcntl.flock` on an open file, so the kernel drops it when the holder dies (kill -9 included) and
a stale lock never blocks a resume. The file holds "pid host" of the last holder, for the messages.
"""

from __future__ import annotations

import errno
import fcntl
import os
import socket
import time
from pathlib import Path

from selfexp.rundir import RunDirError

LOCK_FILE = ".lock"
# a reader's probe (active_writer) holds a shared lock for microseconds; a writer starting at that moment retries
_RETRY_S = 0.5


def lock_path(run: str | os.PathLike) -> Path:
    return Path(run) / LOCK_FILE


def _holder(fd: int) -> str:
    """'pid 1234 on host foo' from the lock file's contents."""
    try:
        text = os.pread(fd, 256, 0).decode(errors="replace").split()
    except OSError:
        text = []
    if len(text) >= 2:
        return f"pid {text[0]} on host {text[1]}"
    return "pid unknown"


class RunLock:
    """Context manager: the exclusive writer lock of a run directory, or RunDirError naming the holder."""

    def __init__(self, run: str | os.PathLike):
        self.run = Path(run)
        self.path = lock_path(run)
        self._fd: int | None = None

    def __enter__(self) -> RunLock:
        try:
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o666)
        except OSError as exc:
            if exc.errno in (errno.EACCES, errno.EPERM, errno.EROFS):
                raise RunDirError(f"{self.run}: the run directory is not writable ({exc.strerror})") from None
            raise
        deadline = time.monotonic() + _RETRY_S
        while True:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                break
            except BlockingIOError:
                if time.monotonic() < deadline:
                    time.sleep(0.05)
                    continue
                holder = _holder(fd)
                os.close(fd)
                raise RunDirError(
                    f"{self.run}: another training job is writing this run ({holder}); "
                    "wait for it to finish or use another hydra.run.dir"
                ) from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()} {socket.gethostname()}\n".encode(), 0)
        self._fd = fd
        return self

    def __exit__(self, *exc) -> None:
        if self._fd is not None:
            os.close(self._fd)  # closing the file releases the flock; the file stays, naming the last holder
            self._fd = None


def active_writer(run: str | os.PathLike) -> str | None:
    """'pid 1234 on host foo' while a training job holds the run's lock, else None (readers only warn)."""
    try:
        fd = os.open(lock_path(run), os.O_RDONLY)
    except OSError:
        return None
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
        except BlockingIOError:
            return _holder(fd)
        fcntl.flock(fd, fcntl.LOCK_UN)
        return None
    finally:
        os.close(fd)
