"""Ctrl-C that stops a long job at a safe point.

Python raises `KeyboardInterrupt` wherever the main thread happens to be when SIGINT arrives. Inside some
library code that is not survivable: tensordict's `to_module` context (used by TorchRL's SAC loss) turns a
`KeyboardInterrupt` raised in its body into `RuntimeError: Converting a tensordict to boolean value is not
permitted`, so an interrupted run looked like a crash (exit 1) instead of an interruption (exit 130).

`stop_at_safe_points()` makes the first Ctrl-C only set a flag; the job calls `check()` where stopping is
safe (between collector batches, between phases) and the `KeyboardInterrupt` is raised there. A second Ctrl-C
raises at once, for a job stuck in a long call. `was_interrupted()` recognises an exception that a library
made out of a `KeyboardInterrupt`, for that second case.
"""

from __future__ import annotations

import os
import signal
import sys
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager

_requested = False
_orphaned = False
_watcher: tuple[int, threading.Thread] | None = None
# how long a job whose launcher died may take to reach its next safe point before it ends itself at once
ORPHAN_GRACE_S = 30.0


def requested() -> bool:
    """Whether a Ctrl-C is waiting to be acted on."""
    return _requested


def check() -> None:
    """Raise `KeyboardInterrupt` if a Ctrl-C arrived since `stop_at_safe_points()` was entered, or if the launcher
    that `watch_parent` watches is gone (checked here too, so a safe point never depends on the watching thread
    having run since)."""
    global _orphaned, _requested
    if _watcher is not None and os.getppid() != _watcher[0]:
        if not _orphaned:
            _say_launcher_gone(_watcher[0])
        _orphaned = _requested = True
    if _requested:
        raise KeyboardInterrupt


def _say_launcher_gone(parent: int) -> None:
    print(
        f"selfexp: the launcher (pid {parent}) is gone; stopping this job (rerun the command to resume)",
        file=sys.stderr,
        flush=True,
    )


def _launcher_pid() -> int:
    """The pid of the process that started this one: multiprocessing's record of it where this is a worker it
    started (so a launcher that died before this call is noticed too), else the current parent."""
    import multiprocessing

    parent = multiprocessing.parent_process()
    return parent.pid if parent is not None and parent.pid else os.getppid()


def watch_parent(poll_s: float = 0.5, grace_s: float = ORPHAN_GRACE_S) -> threading.Thread:
    """End this job when the process that started it dies (a launcher's worker, e.g. joblib's loky).

    A loky worker outlives its parent when the parent is killed (SIGKILL, or SIGTERM, whose default action skips
    every cleanup), and would train on, holding its run's lock. A daemon thread notices that the parent pid
    changed (the worker was re-parented), stops the job at its next safe point as Ctrl-C does (`check()`), and
    after `grace_s` ends this process and its own children at once; a finished phase is on disk either way.
    """
    global _watcher
    parent = _launcher_pid()
    if _watcher is not None and _watcher[0] == parent and _watcher[1].is_alive():
        return _watcher[1]  # a worker that runs a second job of the sweep: one watch is enough

    def watch() -> None:
        global _orphaned, _requested
        while os.getppid() == parent:
            time.sleep(poll_s)
        if not _orphaned:  # else check() has said it
            _orphaned = _requested = True
            _say_launcher_gone(parent)
        time.sleep(grace_s)
        exit_orphan()

    thread = threading.Thread(target=watch, name="selfexp-parent-watch", daemon=True)
    thread.start()
    _watcher = (parent, thread)
    return thread


def end_jobs_on_sigterm() -> None:
    """For a sweep's launcher process: a SIGTERM ends the jobs it started (and their own children) with it, as a
    SIGTERM to the launcher alone ends an in-process job. The jobs' own watch (`watch_parent`) stays for a launcher
    that is SIGKILLed. A finished phase is on disk either way, and the same command resumes."""

    def on_term(signum, frame) -> None:
        _signal_descendants(signal.SIGTERM)
        os._exit(128 + signum)

    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGTERM, on_term)


def orphaned() -> bool:
    """Whether `watch_parent` found the launcher gone."""
    return _orphaned


def exit_orphan(code: int = 130) -> None:
    """End a job whose launcher is gone, and its own children (the monitor's worker, W&B's service), at once:
    nobody is left to collect its result, and the launcher's worker loop would otherwise keep the process."""
    _signal_descendants(signal.SIGKILL)
    sys.stderr.flush()
    os._exit(code)


def _signal_descendants(sig: int) -> None:
    """Send `sig` to this process's children, theirs and so on (one already gone is skipped)."""
    from selfexp.cores import descendants

    for pid in descendants(os.getpid()):
        try:
            os.kill(pid, sig)
        except OSError:
            pass


def _on_sigint(signum, frame) -> None:
    global _requested
    if _requested:
        raise KeyboardInterrupt
    _requested = True
    print(
        "selfexp: Ctrl-C: stopping at the end of this step (press Ctrl-C again to stop at once)",
        file=sys.stderr,
        flush=True,
    )


@contextmanager
def stop_at_safe_points(*, then_exit: bool = False) -> Iterator[bool]:
    """Defer the first Ctrl-C to the next `check()`; yields whether the deferral is in place.

    It is in place only in the main thread and only where SIGINT has Python's default handler: a job
    started in the background (SIGINT ignored) or under a handler of its owner's is left as it is.
    `then_exit=True` is for an app that exits once interrupted: SIGINT is then ignored from the moment the
    job has stopped, so a further Ctrl-C cannot break the interpreter's exit handlers half-way.
    """
    global _requested
    installed = (
        threading.current_thread() is threading.main_thread()
        and signal.getsignal(signal.SIGINT) is signal.default_int_handler
    )
    if installed:
        _requested = False
        signal.signal(signal.SIGINT, _on_sigint)
    try:
        yield installed
    except BaseException as exc:
        if installed and then_exit and was_interrupted(exc):
            signal.signal(signal.SIGINT, signal.SIG_IGN)
            installed = False
        raise
    finally:
        if installed:
            signal.signal(signal.SIGINT, signal.default_int_handler)
            _requested = False


def was_interrupted(exc: BaseException) -> bool:
    """Whether `exc` is a `KeyboardInterrupt`, or an error raised while one was being handled."""
    seen: set[int] = set()
    e: BaseException | None = exc
    while e is not None and id(e) not in seen:
        if isinstance(e, KeyboardInterrupt):
            return True
        seen.add(id(e))
        e = e.__context__
    return False
