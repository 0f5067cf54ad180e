"""Logging for the Hydra apps: what they say reaches the console and the run directory's log file.

`conf/hydra/job_logging/selfexp.yaml` wires the handlers; this module holds the console format and the
loggers the training and analysis apps write through (the replay app logs to `selfexp.hardware`).
"""

from __future__ import annotations

import logging

TRAIN = logging.getLogger("selfexp.train")
ANALYSIS = logging.getLogger("selfexp.analysis")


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
