"""Plain-file forms of the analysis tables: CSV bytes and JSON-safe values."""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Sequence


def jsonable(obj):
    """Plain JSON values: NaN becomes null and infinities the strings 'inf' / '-inf'."""
    if isinstance(obj, float):
        if math.isnan(obj):
            return None
        if math.isinf(obj):
            return "inf" if obj > 0 else "-inf"
        return obj
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [jsonable(v) for v in obj]
    if hasattr(obj, "item") and callable(obj.item):
        return jsonable(obj.item())
    return obj


def csv_bytes(rows: Sequence[dict]) -> bytes:
    """Rows of dicts as CSV (columns from the first row; an empty file when there are no rows)."""
    if not rows:
        return b""
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(rows[0]), lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    return buf.getvalue().encode()
