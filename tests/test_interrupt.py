"""Ctrl-C handling of long jobs (selfexp.interrupt)."""

import os
import signal

import pytest
import torch
from tensordict import TensorDict

from selfexp import interrupt


@pytest.fixture
def python_sigint():
    """SIGINT with Python's own handler, as in a terminal (a background test run inherits 'ignore')."""
    before = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, before)


def _ctrl_c() -> None:
    os.kill(os.getpid(), signal.SIGINT)
    for _ in range(1000):  # the handler runs in the main thread at the next bytecode boundary
        pass


def test_first_ctrl_c_waits_for_a_safe_point_and_the_second_stops_at_once(python_sigint, capsys):
    with interrupt.stop_at_safe_points() as deferred:
        assert deferred
        interrupt.check()  # nothing pending: no-op
        _ctrl_c()
        assert interrupt.requested()
        assert "stopping at the end of this step" in capsys.readouterr().err
        with pytest.raises(KeyboardInterrupt):
            interrupt.check()
        with pytest.raises(KeyboardInterrupt):
            _ctrl_c()
    # everything as it was: Python's handler, nothing pending
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    assert not interrupt.requested()
    interrupt.check()


def test_an_ignored_sigint_is_left_ignored(python_sigint):
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    with interrupt.stop_at_safe_points() as deferred:
        assert not deferred
        assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN
    assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN


def _raise_inside_to_module(exc: BaseException) -> BaseException:
    """Raise `exc` in the body of tensordict's `to_module` context, the way TorchRL's SAC loss runs its actor."""
    net = torch.nn.Linear(3, 2)
    params = TensorDict.from_module(net)
    try:
        with params.to_module(net):
            raise exc
    except BaseException as caught:  # noqa: BLE001 - what the library lets out is the point
        return caught
    raise AssertionError("nothing was raised")


def test_a_ctrl_c_that_a_library_turned_into_another_error_still_counts_as_an_interruption():
    caught = _raise_inside_to_module(KeyboardInterrupt())
    assert interrupt.was_interrupted(caught)
    assert not interrupt.was_interrupted(_raise_inside_to_module(ValueError("bad")))
    try:
        try:
            raise KeyboardInterrupt
        except KeyboardInterrupt:
            raise RuntimeError("while handling") from None  # `from None` hides the cause, not the context
    except RuntimeError as exc:
        assert interrupt.was_interrupted(exc)


def test_an_app_that_exits_once_interrupted_ignores_further_ctrl_c(python_sigint):
    with pytest.raises(KeyboardInterrupt):
        with interrupt.stop_at_safe_points(then_exit=True):
            _ctrl_c()
            interrupt.check()
    assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN
    _ctrl_c()  # ignored: the exit handlers that run next are not broken
    # a job that ends without an interruption gives Python's handler back
    signal.signal(signal.SIGINT, signal.default_int_handler)
    with interrupt.stop_at_safe_points(then_exit=True):
        pass
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_a_safe_point_stops_a_job_whose_launcher_is_gone_without_the_watching_thread(monkeypatch, capsys):
    """The launcher's pid on record is not this process's parent any more (it died, the job was re-parented): the
    next safe point stops the job as an orphan even if the watching thread has not run since."""
    import threading

    idle = threading.Thread(target=lambda: None)  # a watcher that never looks
    monkeypatch.setattr(interrupt, "_watcher", (os.getppid() + 100_000, idle))
    monkeypatch.setattr(interrupt, "_orphaned", False)
    monkeypatch.setattr(interrupt, "_requested", False)
    with pytest.raises(KeyboardInterrupt):
        interrupt.check()
    assert interrupt.orphaned()
    assert "is gone; stopping this job" in capsys.readouterr().err
    monkeypatch.setattr(interrupt, "_watcher", (os.getppid(), idle))
    monkeypatch.setattr(interrupt, "_orphaned", False)
    monkeypatch.setattr(interrupt, "_requested", False)
    interrupt.check()  # the launcher is this process's parent: nothing to stop
    assert not interrupt.orphaned()
