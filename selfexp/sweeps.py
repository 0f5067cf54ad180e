"""Command-line sugar for Hydra sweeps: `seed=0-9` means the inclusive range 0..9."""

from __future__ import annotations

import re
from collections.abc import Sequence

# keys whose `A-B` value is an inclusive integer range (Hydra itself reads `0-9` as the string "0-9")
RANGE_KEYS = ("seed", "network.width", "network.depth", "profile.cycles")
_RANGE = re.compile(r"^(?P<key>[\w.]+)=(?P<a>-?\d+)-(?P<b>\d+)(?::(?P<step>\d+))?$")


def expand_ranges(argv: Sequence[str], keys: Sequence[str] = RANGE_KEYS) -> list[str]:
    """Rewrite `key=A-B` (and `key=A-B:STEP`) into Hydra's `key=range(A,B+1[,STEP])`; other args unchanged."""
    out = []
    for arg in argv:
        m = _RANGE.match(arg)
        if m and m["key"].lstrip("+~") in keys:
            a, b = int(m["a"]), int(m["b"])
            if b < a:
                raise SystemExit(f"selfexp: {arg}: the range end {b} is below its start {a}")
            step = f",{m['step']}" if m["step"] else ""
            out.append(f"{m['key']}=range({a},{b + 1}{step})")
        else:
            out.append(arg)
    return out
