"""Keep this process's cores out of idle halts while a batched env is open (EnvConfig.keep_cores_awake).

On some virtual machines a vCPU with nothing to run halts at once (for example a KVM guest booted with the
`haltpoll` idle driver and `haltpoll.guest_halt_poll_ns=0`), and a thread that slept, even for 50 us, then ran
1.2-1.75x slower for several milliseconds on the VM of docs/benchmarks.md. MuJoCo's thread pool sleeps between control
steps and its caller sleeps while the pool works, so every step pays. `benchmarks/env_throughput.py` measures
MuJoCo's loop and our env with and without the cores kept awake, which shows whether a machine is of this kind.

While held, one thread per CPU of the process's affinity mask, pinned to its CPU and scheduled SCHED_IDLE (it runs
only when nothing else on that CPU wants to, and yields to any other thread at once), spins in
`pthread_spin_lock` with the GIL released, so no CPU ever goes idle. The price: those CPUs show as fully busy and
draw power while any such env is open, and a spinning hyperthread takes execution units from its sibling. Linux
only. Results do not depend on it (physics is the same on any thread).
"""

from __future__ import annotations

import contextlib
import ctypes
import ctypes.util
import os
import sys
import threading
from collections.abc import Iterator

_lock = threading.Lock()
_holders = 0
_spinners: list[threading.Thread] = []
_spin_word: ctypes.c_int | None = None
_libc: ctypes.CDLL | None = None


def _load_libc() -> ctypes.CDLL:
    if not sys.platform.startswith("linux") or not hasattr(os, "SCHED_IDLE"):
        raise RuntimeError(f"keep_cores_awake needs Linux (SCHED_IDLE threads); this is {sys.platform}")
    lib = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
    for name in ("pthread_spin_init", "pthread_spin_lock", "pthread_spin_unlock"):
        if not hasattr(lib, name):
            raise RuntimeError(f"keep_cores_awake needs {name} from the C library, which this one lacks")
        getattr(lib, name).restype = ctypes.c_int
    return lib


def _spin(cpu: int, word: ctypes.c_int, libc: ctypes.CDLL) -> None:
    try:
        os.sched_setaffinity(0, {cpu})
        os.sched_setscheduler(0, os.SCHED_IDLE, os.sched_param(0))
    except OSError:
        return  # a CPU we may not use, or a policy we may not take: this one stays asleep
    # blocks (spinning, GIL released by ctypes) until release() unlocks the word; then hands it on
    libc.pthread_spin_lock(ctypes.byref(word))
    libc.pthread_spin_unlock(ctypes.byref(word))


def acquire() -> None:
    """Start the spinners if this is the first holder."""
    global _holders, _spin_word, _libc
    with _lock:
        if _holders == 0:
            _libc = _libc or _load_libc()
            word = ctypes.c_int(0)
            _libc.pthread_spin_init(ctypes.byref(word), 0)
            _libc.pthread_spin_lock(ctypes.byref(word))  # held by us: the spinners wait on it
            _spin_word = word
            _spinners[:] = [
                threading.Thread(
                    target=_spin, args=(cpu, word, _libc), name=f"selfexp-awake-{cpu}", daemon=True
                )
                for cpu in sorted(os.sched_getaffinity(0))
            ]
            for t in _spinners:
                t.start()
        _holders += 1


def release() -> None:
    """Stop the spinners when the last holder lets go."""
    global _holders, _spin_word
    with _lock:
        if _holders == 0:
            return
        _holders -= 1
        if _holders == 0 and _spin_word is not None and _libc is not None:
            _libc.pthread_spin_unlock(ctypes.byref(_spin_word))
            for t in _spinners:
                t.join()
            _spinners.clear()
            _spin_word = None


@contextlib.contextmanager
def held(enabled: bool = True) -> Iterator[None]:
    """The cores kept awake for the duration of a `with` block (nothing happens when not enabled)."""
    if not enabled:
        yield
        return
    acquire()
    try:
        yield
    finally:
        release()


def holders() -> int:
    """How many open envs hold the cores awake."""
    return _holders


def spinner_threads() -> list[threading.Thread]:
    """The spinning threads now running (empty when nobody holds the cores awake)."""
    return [t for t in _spinners if t.is_alive()]


def _after_fork_in_child() -> None:
    # a forked child has only the forking thread: it starts with nobody holding and no spinners
    global _holders, _spin_word, _lock
    _lock = threading.Lock()
    _holders, _spin_word = 0, None
    _spinners.clear()


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_after_fork_in_child)
