"""The report as one self-contained HTML page: inline CSS, figures as base64 PNG ``data:``
URIs (no external URL, opens offline). Large tables stay on the page collapsed in
``<details>``, with a relative link to their CSV copy next to the page, and so do the figures
of every design behind the featured designs' ones."""

from __future__ import annotations

import base64
import html
import re
from typing import Any, Mapping

from recoilctl.report.blocks import Block, Heading, Paragraph, Table
from recoilctl.report.document import render_figures, report_blocks, title
from recoilctl.report.format import MISSING

_CSS = """
body{font-family:system-ui,-apple-system,"Segoe UI",sans-serif;max-width:88rem;margin:2rem auto;
padding:0 1rem;color:#1b1b1b;line-height:1.45}
h1{border-bottom:2px solid #444;padding-bottom:.3rem}
h2{margin-top:2.2rem;border-bottom:1px solid #bbb}
.scroll{overflow-x:auto}
table{border-collapse:collapse;margin:.8rem 0;font-size:.88rem}
caption{caption-side:top;text-align:left;font-weight:600;padding:.3rem 0}
th,td{border:1px solid #ccc;padding:.25rem .5rem;text-align:right;vertical-align:top}
th{background:#f0f0f0}td:first-child,th:first-child,.text{text-align:left}
td.text{white-space:nowrap}td.wrap,td.long{white-space:normal}td.long{min-width:15rem}
p,figcaption{max-width:72rem}
details{margin:.6rem 0}summary{cursor:pointer;font-weight:600}
p.csv{margin:.2rem 0 .8rem;font-size:.88rem}
figure{margin:1.2rem 0}figure img{max-width:100%;height:auto;border:1px solid #ddd}
figcaption{font-style:italic;font-size:.9rem;color:#333;margin-top:.3rem}
.verdict{background:#f4f8ff;border-left:4px solid #3366aa;padding:.6rem 1rem}
"""
_NUMBER = re.compile(r"^-?\d+(\.\d+)?(e[+-]\d+)?$")
_WRAP, _LONG = 20, 40
"""Characters from which a text cell may wrap, and from which it also widens its column."""


def data_uri(png: bytes) -> str:
    """PNG bytes as a ``data:image/png;base64,...`` URI."""
    return "data:image/png;base64," + base64.b64encode(png).decode("ascii")


def _numeric(cell: str) -> bool:
    return bool(_NUMBER.match(cell)) or cell == MISSING


def _td(cell: str) -> str:
    """A cell, right-aligned when it holds a number (or no value), left-aligned text else;
    a short text (a design name) stays on one line, a longer one wraps, a long one (an error
    message) wraps in a wide column."""
    if _numeric(cell):
        return f"<td>{html.escape(cell)}</td>"
    kind = "text long" if len(cell) >= _LONG else "text wrap" if len(cell) >= _WRAP else "text"
    return f'<td class="{kind}">{html.escape(cell)}</td>'


def _table(t: Table) -> str:
    e = html.escape
    text = {j for r in t.rows for j, c in enumerate(r) if not _numeric(c)}
    head = "".join(f'<th class="text">{e(h)}</th>' if j in text else f"<th>{e(h)}</th>"
                   for j, h in enumerate(t.header))
    body = "".join("<tr>" + "".join(_td(c) for c in r) + "</tr>" for r in t.rows)
    ident = f' id="{e(t.table_id)}"' if t.table_id else ""
    out = (f'<div class="scroll"><table{ident}><caption>{e(t.caption)}</caption><thead><tr>'
           f"{head}</tr></thead><tbody>{body}</tbody></table></div>")
    if t.collapsed:
        out = f"<details><summary>{e(t.caption)}</summary>{out}</details>"
    if t.csv:
        out += (f'\n<p class="csv">As CSV: <a href="{e(t.csv.path)}">{e(t.csv.path)}</a> '
                f"({e(t.csv.description)})</p>")
    return out


def _block(b: Block, pngs: Mapping[str, bytes]) -> str:
    e = html.escape
    if isinstance(b, Heading):
        return f"<h{b.level}>{e(b.text)}</h{b.level}>"
    if isinstance(b, Paragraph):
        return f'<p class="verdict">{e(b.text)}</p>' if b.verdict else f"<p>{e(b.text)}</p>"
    if isinstance(b, Table):
        return _table(b)
    out = (f'<figure id="fig-{e(b.name)}"><img src="{data_uri(pngs[b.name])}" '
           f'alt="{e(b.alt)}"><figcaption>{e(b.caption)}</figcaption></figure>')
    return f"<details><summary>{e(b.alt)}</summary>{out}</details>" if b.collapsed else out


def render_html(results: Mapping[str, Any], *,
                figures: Mapping[str, bytes] | None = None) -> str:
    """The report as one self-contained HTML page (inline CSS, figures as ``data:`` URIs).

    Parameters
    ----------
    results : Mapping
        The ``results.json`` dictionary.
    figures : Mapping[str, bytes], optional
        Already rendered PNGs (:func:`~recoilctl.report.document.render_figures`) to reuse;
        default render them.
    """
    pngs = render_figures(results) if figures is None else figures
    body = "\n".join(_block(b, pngs) for b in report_blocks(results))
    return ("<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n"
            f"<title>{html.escape(title(results))}</title>\n<style>{_CSS}</style>\n</head>\n"
            f"<body>\n{body}\n</body>\n</html>\n")
