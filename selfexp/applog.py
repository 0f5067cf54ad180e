"""Logging for the training and analysis apps: what they say reaches the console and the job's log file.

`conf/hydra/job_logging/selfexp.yaml` wires the handlers; this module holds the console's filter and format.
"""

from __future__ import annotations

import logging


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
