"""Logging for the training and analysis apps: what they say reaches the console and the job's log file.

`conf/hydra/job_logging/selfexp.yaml` wires the handlers; this module holds the console's filter and format.
"""

from __future__ import annotations

import logging
import sys


class BelowWarning(logging.Filter):
    """Passes INFO and below: those go to stdout, warnings and errors to stderr."""

    def filter(self, record: logging.LogRecord) -> bool:
        return record.levelno < logging.WARNING


class ConsoleFormatter(logging.Formatter):
    """The message alone for INFO and below; `LEVEL: message` for warnings and errors."""

    def format(self, record: logging.LogRecord) -> str:
        text = super().format(record)
        if record.levelno >= logging.WARNING:
            return f"{record.levelname}: {text}"
        return text


class LogFile(logging.FileHandler):
    """The job's log file. A full disk drops its lines quietly (the console shows them, and the app's own next
    write ends the job in one line) instead of logging's many-line "--- Logging error ---" report per line."""

    def handleError(self, record: logging.LogRecord) -> None:
        from selfexp.io import is_disk_full

        if is_disk_full(sys.exc_info()[1]):
            return
        super().handleError(record)
