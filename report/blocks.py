"""The report as data: a list of blocks (headings, paragraphs, tables, figures) that the HTML
and the Markdown renderers both draw, so the two pages hold the same content.

A figure of every design, kept one click away behind the featured designs' figure, is
``collapsed``: folded in ``<details>`` in the HTML, a link to its PNG in the Markdown.

A large table also carries a :class:`CsvFile`, its full-precision copy written next to the
report (``tables/<name>.csv``): the HTML keeps the table collapsed and links the file, the
Markdown only links it.
"""

from __future__ import annotations

import io
from csv import writer as csv_writer
from dataclasses import dataclass
from typing import Any, Iterable

from recoilctl.report.format import format_value

TABLE_DIR = "tables"
"""Folder, next to the reports, of the large tables' CSV files."""


@dataclass(frozen=True)
class Heading:
    """A section heading (level 1 is the title)."""

    level: int
    text: str


@dataclass(frozen=True)
class Paragraph:
    """Running text; ``verdict`` marks the run's conclusion."""

    text: str
    verdict: bool = False


@dataclass(frozen=True)
class CsvFile:
    """A table's values as stored in the results, kept as a CSV file.

    Parameters
    ----------
    path : str
        Path relative to the report (``tables/tuning_zeta_exact.csv``).
    description : str
        One line saying what the file holds.
    rows : tuple of tuple
        Every row, the header first, values unformatted (None is an empty cell).
    """

    path: str
    description: str
    rows: tuple[tuple[Any, ...], ...]

    def text(self) -> str:
        """The CSV text (floats as their shortest round-tripping ``repr``)."""
        buf = io.StringIO()
        writer = csv_writer(buf, lineterminator="\n")
        writer.writerows(["" if v is None else v for v in row] for row in self.rows)
        return buf.getvalue()


@dataclass(frozen=True)
class Table:
    """A table of formatted cells; ``collapsed`` folds it away in the HTML, ``csv`` keeps it
    in a file that the Markdown links instead of showing the table."""

    caption: str
    header: tuple[str, ...]
    rows: tuple[tuple[str, ...], ...]
    table_id: str | None = None
    collapsed: bool = False
    csv: CsvFile | None = None


@dataclass(frozen=True)
class Figure:
    """A figure by name (:data:`recoilctl.report.document.FIGURES`) with its caption;
    ``collapsed`` folds it away in the HTML (one click opens it) and makes it a link in the
    Markdown."""

    name: str
    caption: str
    collapsed: bool = False

    @property
    def alt(self) -> str:
        """The image's alternative text: the caption's first sentence."""
        return self.caption.split(". ", 1)[0].rstrip(".")


Block = Heading | Paragraph | Table | Figure


def table(caption: str, header: Iterable[str], rows: Iterable[Iterable[Any]], *,
          table_id: str | None = None, collapsed: bool = False,
          csv: CsvFile | None = None) -> Table:
    """A table whose cells are formatted values (strings pass through)."""
    return Table(caption, tuple(header), tuple(tuple(format_value(v) for v in r) for r in rows),
                 table_id, collapsed, csv)
