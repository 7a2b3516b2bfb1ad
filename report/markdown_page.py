"""The report as Markdown, block for block the HTML page's content, except that a table kept
in a CSV file is only linked (with its one-line description), not written out, and a
collapsed figure (every design's, behind the featured ones') is only linked.

Figures link ``<figure_dir>/<name>.png`` files when given a ``figure_dir`` (many Markdown
viewers drop ``data:`` images) and embed ``data:`` URIs without one.
"""

from __future__ import annotations

import re
from typing import Any, Callable, Iterable, Mapping

from recoilctl.report.blocks import Block, Heading, Paragraph, Table
from recoilctl.report.document import render_figures, report_blocks
from recoilctl.report.html_page import data_uri

_MD_SPECIAL = re.compile(r"([\\`*_|<>])")


def md_escape(text: str) -> str:
    """Text as literal Markdown: special characters backslash-escaped, one line."""
    return _MD_SPECIAL.sub(r"\\\1", " ".join(str(text).split()))


def _link_text(text: str) -> str:
    """Text inside ``[...]`` of a link: escaped, brackets included."""
    return re.sub(r"([\[\]])", r"\\\1", md_escape(text))


def _table(t: Table) -> str:
    if t.csv:
        return f"- [{_link_text(t.csv.path)}]({t.csv.path}): {md_escape(t.csv.description)}"

    def line(cells: Iterable[str]) -> str:
        return "| " + " | ".join(md_escape(c) for c in cells) + " |"

    return "\n".join([f"**{md_escape(t.caption)}**", "", line(t.header),
                      "|" + "|".join("---" for _ in t.header) + "|"]
                     + [line(r) for r in t.rows])


def _block(b: Block, image: Callable[[str], str]) -> str:
    if isinstance(b, Heading):
        return "#" * b.level + " " + md_escape(b.text)
    if isinstance(b, Paragraph):
        return ("> " if b.verdict else "") + md_escape(b.text)
    if isinstance(b, Table):
        return _table(b)
    if b.collapsed:
        rest = b.caption[len(b.alt):].lstrip(". ")
        return f"- [{_link_text(b.alt)}]({image(b.name)})" + (f": {md_escape(rest)}" if rest
                                                                else "")
    return f"![{_link_text(b.alt)}]({image(b.name)})\n\n*{md_escape(b.caption)}*"


def render_markdown(results: Mapping[str, Any], *, figure_dir: str | None = None,
                    figures: Mapping[str, bytes] | None = None) -> str:
    """The report as Markdown with the same tables, numbers and captions as the HTML; a table
    kept in a CSV file (:func:`~recoilctl.report.document.render_tables`) is a link to it.

    Parameters
    ----------
    results : Mapping
        The ``results.json`` dictionary.
    figure_dir : str, optional
        Relative folder of the figure files: images link ``<figure_dir>/<name>.png`` (the
        caller writes :func:`~recoilctl.report.document.render_figures`'s PNGs there).
        Default: embed ``data:`` URIs.
    figures : Mapping[str, bytes], optional
        Already rendered PNGs to reuse when embedding.
    """
    if figure_dir is not None:
        def image(name: str) -> str:
            return f"{figure_dir}/{name}.png"
    else:
        pngs = render_figures(results) if figures is None else figures

        def image(name: str) -> str:
            return data_uri(pngs[name])
    return "\n\n".join(_block(b, image) for b in report_blocks(results)) + "\n"
