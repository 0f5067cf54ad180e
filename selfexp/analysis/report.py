"""A self-contained report.html: figures as embedded PNGs, statistics, tables, timings and the config.

A small script writes, once the page has loaded, how many images decoded (naturalWidth > 0) into the
element `#images-decoded`, so a headless browser's dumped DOM shows whether every figure rendered.
"""

from __future__ import annotations

import base64
import html
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

_STYLE = """
body { font-family: system-ui, sans-serif; margin: 1.5em auto; max-width: 1250px; color: #222; }
h1 { font-size: 1.5em; } h2 { font-size: 1.2em; border-bottom: 1px solid #ddd; margin-top: 1.6em; }
table { border-collapse: collapse; font-size: 0.8em; margin: 0.5em 0; }
th, td { border: 1px solid #ccc; padding: 2px 6px; text-align: right; }
th { background: #f2f2f2; } td.text { text-align: left; }
figure { margin: 1em 0; } figure img { max-width: 100%; border: 1px solid #eee; }
figcaption { font-size: 0.85em; color: #444; } pre { background: #f7f7f7; padding: 0.6em; font-size: 0.8em; }
.note { color: #8a4b00; }
"""

_SCRIPT = """
window.addEventListener('load', function () {
  var imgs = Array.prototype.slice.call(document.querySelectorAll('img.figure'));
  var ok = imgs.filter(function (im) { return im.complete && im.naturalWidth > 0; }).length;
  var el = document.getElementById('images-decoded');
  el.textContent = ok + '/' + imgs.length;
  el.setAttribute('data-decoded', String(ok));
  el.setAttribute('data-total', String(imgs.length));
});
"""


@dataclass
class FigureEntry:
    """One figure of the report: file stem, caption and PNG bytes."""

    name: str
    caption: str
    png: bytes


def fmt(v) -> str:
    """A table cell: floats to 4 significant digits, NaN as an em dash."""
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        if math.isnan(v):
            return "—"
        if math.isinf(v):
            return "∞" if v > 0 else "−∞"
        return f"{v:.4g}" if abs(v) < 1e5 else f"{v:.6g}"
    return html.escape(str(v))


def html_table(
    columns: Sequence[str], rows: Sequence[Mapping | Sequence], max_rows: int | None = None
) -> str:
    """An HTML table of dict rows (by column) or sequences; long tables are cut with a note."""
    shown = rows if max_rows is None else rows[:max_rows]
    head = "".join(f"<th>{html.escape(c)}</th>" for c in columns)
    body = []
    for r in shown:
        cells = [r.get(c, "") for c in columns] if isinstance(r, Mapping) else list(r)
        body.append(
            "<tr>"
            + "".join(f'<td class="{"text" if isinstance(v, str) else ""}">{fmt(v)}</td>' for v in cells)
            + "</tr>"
        )
    note = ""
    if max_rows is not None and len(rows) > max_rows:
        note = f'<p class="note">showing {max_rows} of {len(rows)} rows; the CSV file holds all of them.</p>'
    return f"<table><thead><tr>{head}</tr></thead><tbody>{''.join(body)}</tbody></table>{note}"


def figure_html(fig: FigureEntry) -> str:
    """An <img> with the PNG embedded as base64, and its caption."""
    data = base64.b64encode(fig.png).decode("ascii")
    return (
        f'<figure id="fig-{html.escape(fig.name)}"><img class="figure" alt="{html.escape(fig.name)}" '
        f'src="data:image/png;base64,{data}"><figcaption><b>{html.escape(fig.name)}</b>: '
        f"{html.escape(fig.caption)}</figcaption></figure>"
    )


def verdict_list(verdicts: Sequence[str]) -> str:
    """The comparison's verdict sentences as a bold list."""
    return '<ul class="verdicts">' + "".join(f"<li><b>{html.escape(v)}</b></li>" for v in verdicts) + "</ul>"


def build_report(
    *,
    title: str,
    intro: Sequence[str],
    sections: Sequence[tuple[str, str]],
    figures: Sequence[FigureEntry],
    config_yaml: str,
    lead: Sequence[str | FigureEntry] = (),
) -> str:
    """The whole page: title, intro lines, the lead (HTML or figures), figures, (heading, HTML) sections, config."""
    total = len(figures) + sum(isinstance(x, FigureEntry) for x in lead)
    parts = [
        "<!DOCTYPE html>",
        '<html lang="en"><head><meta charset="utf-8">',
        f"<title>{html.escape(title)}</title><style>{_STYLE}</style></head><body>",
        f"<h1>{html.escape(title)}</h1>",
        *(f"<p>{html.escape(line)}</p>" for line in intro),
        f'<p>figures decoded: <span id="images-decoded" data-decoded="-1" data-total="{total}">'
        "not checked (JavaScript off)</span></p>",
        *(figure_html(x) if isinstance(x, FigureEntry) else x for x in lead),
        "<h2>Figures</h2>",
        *(figure_html(f) for f in figures),
    ]
    for heading, body in sections:
        parts += [f"<h2>{html.escape(heading)}</h2>", body]
    parts += ["<h2>Configuration</h2>", f"<pre>{html.escape(config_yaml)}</pre>"]
    parts += [f"<script>{_SCRIPT}</script>", "</body></html>"]
    return "\n".join(parts) + "\n"
