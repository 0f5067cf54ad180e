"""SIGINT and SIGTERM during a replay: a request to stop between frames, never an exception mid-shutdown.

Python raises `KeyboardInterrupt` wherever the main thread is when SIGINT arrives. A second signal that
arrives while the first one unwinds the streaming loop lands in its `finally`, before torque off is written,
and leaves the servos powered. Here no signal raises: each one only records that a stop was asked for (the
signals are kept), and the streaming loop checks `requested` between frames, so torque off and the
flush that follows it always run to the end.
"""

from __future__ import annotations

import signal
import threading
import time
from types import FrameType

SIGNALS = (signal.SIGINT, signal.SIGTERM)
NAMES = {signal.SIGINT: "Ctrl-C (SIGINT)", signal.SIGTERM: "SIGTERM"}
# longest sleep between two looks at the stop request, so a slow frame rate still stops promptly
SLICE_S = 0.02


class DeferredStop:
    """Context manager: SIGINT/SIGTERM set `requested` instead of raising; after a stop, they stay ignored.

    Outside the main thread (where signal handlers cannot be installed) it never requests a stop.
    """

    def __init__(self) -> None:
        # distinct signals received, in the order Python handled them (two arriving together: by number)
        self.received: list[int] = []
        self._previous: dict[int, object] = {}

    @property
    def requested(self) -> bool:
        return bool(self.received)

    @property
    def reason(self) -> str:
        """Why the replay stops: the signals that asked for it ("" when none did)."""
        if self.received == [signal.SIGINT]:
            return "interrupted (Ctrl-C)"
        return "stopped by " + " and ".join(NAMES[s] for s in self.received) if self.received else ""

    def _on_signal(self, signum: int, frame: FrameType | None) -> None:
        # no raise and no I/O here: the handler may run at any point of the shutdown
        if signum not in self.received:
            self.received.append(signum)

    def sleep(self, seconds: float) -> None:
        """Sleep, but return early once a stop is requested."""
        end = time.perf_counter() + seconds
        while not self.requested:
            left = end - time.perf_counter()
            if left <= 0:
                return
            time.sleep(min(left, SLICE_S))

    def __enter__(self) -> DeferredStop:
        if threading.current_thread() is threading.main_thread():
            self._previous = {s: signal.signal(s, self._on_signal) for s in SIGNALS}
        return self

    def __exit__(self, *exc) -> None:
        # after a stop the app is on its way out: a further signal must not break that exit into a traceback
        for s, previous in self._previous.items():
            signal.signal(s, signal.SIG_IGN if self.requested else previous)
        self._previous = {}
