"""Sizes that cannot fit: what a command's arrays will take, against the memory this machine has available,
refused in one line before anything is allocated or written. The estimates live beside what allocates
(selfexp.training.sac.replay_buffer_bytes, BatchedMujocoEnv.bytes_per_world,
selfexp.subnet.structure.structure_bytes); this module only compares them."""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from selfexp.io import size_text

MEMINFO = Path("/proc/meminfo")


class SizeTooBig(ValueError):
    """A setting whose arrays cannot fit in the memory available (the one-line message of cannot_fit)."""


@dataclass(frozen=True)
class Need:
    """What one setting makes a command allocate: `key` as the user wrote it (`profile.buffer_size=...`)."""

    key: str
    what: str
    bytes: int
    device: str = "cpu"


def available_bytes(device: str = "cpu") -> int | None:
    """Memory a new allocation can take now: a GPU's free memory, or the host's MemAvailable (what the kernel can
    give without swapping, page cache included); None where neither can be read."""
    if device.startswith("cuda"):
        import torch

        try:
            return int(torch.cuda.mem_get_info(torch.device(device))[0])
        except (RuntimeError, AssertionError, ValueError):
            return None
    try:
        for line in MEMINFO.read_text().splitlines():
            if line.startswith("MemAvailable:"):
                return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:  # not Linux: the free physical pages (a lower bound of what can be had)
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return None


def cannot_fit(needs: Sequence[Need]) -> str | None:
    """One line naming the key whose arrays cannot fit (the largest, with the total where the others add to it)
    and the memory available, or None when everything fits (or the memory available is unknown)."""
    for device in dict.fromkeys(n.device for n in needs):
        here = [n for n in needs if n.device == device]
        total = sum(n.bytes for n in here)
        available = available_bytes(device)
        if available is None or total <= available:
            continue
        top = max(here, key=lambda n: n.bytes)
        with_rest = f" ({size_text(total)} with the rest)" if total - top.bytes > 0.05 * total else ""
        where = "this machine has" if device == "cpu" else f"{device} has"
        return (
            f"{top.key}: ~{size_text(top.bytes)} for {top.what}{with_rest}, "
            f"{where} {size_text(available)} available; choose a smaller value"
        )
    return None
