"""The one-line value checks the config schemas share: a key, the bad value and what is allowed."""

from __future__ import annotations

import math


def require_choice(key: str, value: object, choices) -> None:
    """A one-line error naming the key, the bad value and the valid choices."""
    if value not in choices:
        raise ValueError(f"{key}={value!r}: choose one of {', '.join(choices)}")


def require_range(
    key: str,
    value: float | None,
    *,
    low: float | None = None,
    high: float | None = None,
    open_low: bool = False,
) -> None:
    """A one-line error unless `value` is a finite number in the allowed range (None passes: unset)."""
    if value is None:
        return
    bounds = [f"> {low:g}" if open_low else f">= {low:g}"] if low is not None else []
    bounds += [f"<= {high:g}"] if high is not None else []
    if (
        not math.isfinite(value)
        or (low is not None and (value < low or (open_low and value == low)))
        or (high is not None and value > high)
    ):
        raise ValueError(
            f"{key}={value!r}: must be a finite number{' ' if bounds else ''}{' and '.join(bounds)}"
        )


def require_not_nan(key: str, value: float) -> None:
    if math.isnan(value):
        raise ValueError(f"{key}=nan: must be a number (inf and -inf are allowed)")


def check_device(key: str, value: str) -> None:
    """Refuse a torch device that does not exist or is not available on this machine, in one line."""
    import torch

    try:
        dev = torch.device(value)
    except (RuntimeError, TypeError):
        raise ValueError(f"{key}={value!r}: not a torch device; use cpu, cuda or cuda:<index>") from None
    if dev.type == "cpu":
        return
    if dev.type == "cuda":
        n = torch.cuda.device_count()
        if n == 0:
            raise ValueError(
                f"{key}={value!r}: no CUDA GPU is visible to torch on this machine; use {key}=cpu"
            )
        if dev.index is not None and dev.index >= n:
            raise ValueError(f"{key}={value!r}: this machine has {n} CUDA GPU(s) (cuda:0 .. cuda:{n - 1})")
        return
    raise ValueError(f"{key}={value!r}: selfexp trains on cpu or cuda[:<index>]")
