"""The comparison report: self-contained HTML, the same content in Markdown, tables equal to the
metrics, failed designs listed, the verdict first, large tables in CSV files, atomic writes."""

from __future__ import annotations

import base64
import copy
import csv
import html
import json
import os
import re
from html.parser import HTMLParser
from pathlib import Path

import pytest

from recoilctl.report import (MISSING, Figure, Table, comparison_columns, comparison_rows,
                              format_value, render_figures, render_html, render_markdown,
                              report_blocks, trade_offs, write_report)

DATA_URI = re.compile(r"data:image/png;base64,[A-Za-z0-9+/=]+")


@pytest.fixture(scope="module")
def pngs(results) -> dict[str, bytes]:
    return render_figures(results)


@pytest.fixture(scope="module")
def page(results, pngs) -> str:
    return render_html(results, figures=pngs)


@pytest.fixture(scope="module")
def markdown(results) -> str:
    return render_markdown(results, figure_dir="figures")


class _Page(HTMLParser):
    """Tables (id, caption, rows of cell text), images and figures of an HTML page."""

    def __init__(self, text: str) -> None:
        super().__init__()
        self.tables: list[dict] = []
        self.images: list[str] = []
        self.figures: list[dict] = []
        self.links: list[str] = []
        self._details = 0
        self._cell: list[str] | None = None
        self._caption: list[str] | None = None
        self._figcaption: list[str] | None = None
        self.feed(text)

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag == "table":
            self.tables.append({"id": a.get("id"), "caption": "", "rows": [],
                                "collapsed": self._details > 0})
        elif tag == "details":
            self._details += 1
        elif tag == "a":
            self.links.append(a["href"])
        elif tag == "tr":
            self.tables[-1]["rows"].append([])
        elif tag in ("td", "th"):
            self._cell = []
        elif tag == "caption":
            self._caption = []
        elif tag == "figure":
            self.figures.append({"images": 0, "caption": None})
        elif tag == "img":
            self.images.append(a["src"])
            if self.figures:
                self.figures[-1]["images"] += 1
        elif tag == "figcaption":
            self._figcaption = []

    def handle_endtag(self, tag):
        if tag == "details":
            self._details -= 1
        elif tag in ("td", "th"):
            self.tables[-1]["rows"][-1].append("".join(self._cell))
            self._cell = None
        elif tag == "caption":
            self.tables[-1]["caption"] = "".join(self._caption)
            self._caption = None
        elif tag == "figcaption":
            self.figures[-1]["caption"] = "".join(self._figcaption)
            self._figcaption = None

    def handle_data(self, data):
        for buf in (self._cell, self._caption, self._figcaption):
            if buf is not None:
                buf.append(data)


def _md_unescape(text: str) -> str:
    return re.sub(r"\\(.)", r"\1", text)


def _md_tables(text: str) -> dict[str, list[list[str]]]:
    """Markdown tables by their bold caption line, header first, separator dropped."""
    out, lines = {}, text.splitlines()
    for i, line in enumerate(lines):
        if line.startswith("**") and line.endswith("**") and i + 2 < len(lines) \
                and lines[i + 2].startswith("| "):
            rows, j = [], i + 2
            while j < len(lines) and lines[j].startswith("|"):
                if not lines[j].startswith("|---"):
                    cells = re.split(r"(?<!\\)\|", lines[j])[1:-1]
                    rows.append([_md_unescape(c.strip()) for c in cells])
                j += 1
            out[_md_unescape(line[2:-2])] = rows
    return out


def _comparison(tables: list[dict]) -> list[list[str]]:
    (table,) = [t for t in tables if t["id"] == "comparison"]
    return table["rows"]


# ---------------------------------------------------------------- self-contained HTML

def test_every_image_is_an_embedded_png_with_a_caption(page, pngs):
    parsed = _Page(page)
    # attitude, position, commands and jitter, each featured and of every design; burst, tuning
    assert parsed.images and len(parsed.images) == len(pngs) == 10
    for src in parsed.images:
        assert src.startswith("data:image/png;base64,")
        assert base64.b64decode(src.split(",", 1)[1]).startswith(b"\x89PNG\r\n\x1a\n")
    assert len(parsed.figures) == len(pngs)
    for fig in parsed.figures:
        assert fig["images"] == 1 and fig["caption"] and len(fig["caption"]) > 20


def test_html_names_no_external_resource(page, markdown):
    text = DATA_URI.sub("", page)
    assert "http" not in text.lower() and "//" not in text
    assert "<style>" in text and "<link" not in text and "<script" not in text
    assert "http" not in markdown.lower()
    # The PNGs themselves carry no writer URL in their metadata.
    for src in _Page(page).images:
        assert b"http" not in base64.b64decode(src.split(",", 1)[1])


# ---------------------------------------------------------------- the comparison table

def test_comparison_rows_are_the_single_shot_metrics(results):
    rows = comparison_rows(results)
    assert [r["design"] for r in rows] == list(results["designs"])
    keys = [k for k, _ in comparison_columns(results)]
    assert "control_effort_N2s" in keys
    for row in rows:
        assert list(row) == keys
        design = results["designs"][row["design"]]
        metrics = (design["single"] or {}).get("metrics") or {}
        for key in ("exit_error_deg", "peak_deviation_deg", "recovery_time_s",
                    "peak_position_excursion_m", "control_effort_N2s", "saturation_time_s"):
            assert row[key] == metrics.get(key)
        assert row["ocp_gap"] == design["ocp_gap"]
    mpc = rows[1]
    assert (mpc["solve_time_median_us"], mpc["solve_time_p99_us"], mpc["fallbacks"]) \
        == (38.25, 412.7, 1)
    assert rows[0]["solve_time_median_us"] is None


def test_html_and_markdown_tables_show_exactly_the_rows(results, page, markdown):
    columns = comparison_columns(results)
    expected = [[label for _, label in columns]] + [
        [format_value(v) for v in row.values()] for row in comparison_rows(results)]
    assert _comparison(_Page(page).tables) == expected
    (md,) = [rows for caption, rows in _md_tables(markdown).items()
             if caption.startswith("Single shot, every design")]
    assert md == expected
    # The numbers as a reader sees them, straight from the fixture's metrics.
    mpc = expected[2]
    assert mpc[:3] == ["mpc_preview", "mpc", "ok"]
    assert mpc[4:8] == ["0.0123", "3.99", "0.812", "0.203"]
    assert mpc[-4:] == ["38.2", "413", "1", "1.35"]
    assert expected[1][6] == MISSING  # pid_thesis never settled within its record


def test_failed_design_is_a_row_with_its_error(results, page, markdown):
    error = results["designs"]["lqr"]["error"]
    (row,) = [r for r in _comparison(_Page(page).tables) if r[0] == "lqr"]
    assert row[1:4] == ["lqr", "failed", error]
    assert set(row[4:]) == {MISSING}
    assert error in _md_unescape(markdown)
    assert "lqr" in _Page(page).figures[1]["caption"]  # named as not drawn


def _filed(results) -> set[str]:
    """Captions of the tables kept in CSV files."""
    return {b.caption for b in report_blocks(results) if isinstance(b, Table) and b.csv}


def test_markdown_has_the_same_tables_and_captions_as_the_html(results, page, markdown, pngs):
    html_tables = {t["caption"]: t["rows"] for t in _Page(page).tables}
    # The Markdown shows every table but those kept in CSV files, which it links instead.
    assert _md_tables(markdown) == {c: r for c, r in html_tables.items()
                                    if c not in _filed(results)}
    assert len(html_tables) >= 12
    figures = [b for b in report_blocks(results) if isinstance(b, Figure)]
    assert [f["caption"] for f in _Page(page).figures] == [b.caption for b in figures]
    md_captions = [_md_unescape(line[1:-1]) for line in markdown.splitlines()
                   if line.startswith("*") and not line.startswith("**")]
    assert md_captions == [b.caption for b in figures if not b.collapsed]
    # A collapsed figure is a link to its PNG in the Markdown, with its caption after it.
    images = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", markdown)
    assert images == [f"figures/{b.name}.png" for b in figures if not b.collapsed]
    linked = re.findall(r"^- \[([^\]]*)\]\((figures/[^)]+)\): (.*)$", markdown, re.MULTILINE)
    assert [(_md_unescape(alt), link, _md_unescape(rest)) for alt, link, rest in linked] == [
        (b.alt, f"figures/{b.name}.png", b.caption[len(b.alt) + 2:]) for b in figures
        if b.collapsed]
    assert [b.name for b in figures if b.collapsed] == [
        "attitude-all", "position-all", "commands-all", "jitter-all"]


def test_markdown_without_a_figure_dir_embeds_the_figures(results, pngs):
    text = render_markdown(results, figures=pngs)
    uris = re.findall(r"\]\((data:image/png;base64,[^)]+)\)", text)
    assert [base64.b64decode(u.split(",", 1)[1]) for u in uris] == list(pngs.values())


def test_verdict_and_trade_offs_name_the_designs(results, page):
    assert html.escape(results["verdict"]["text"]) in page
    sentence = trade_offs(results)
    assert ("best aim at exit: mpc_preview (0.0123 deg); smallest peak deviation: mpc_preview "
            "(3.99 deg); fastest recovery: mpc_preview (0.812 s); smallest position "
            "excursion: pid_thesis (0.142 m)") in sentence
    assert sentence in page


def test_report_without_tuning_or_ocp(results):
    bare = copy.deepcopy(results)
    bare["tuning"], bare["ocp"] = None, None
    text = render_markdown(bare, figure_dir="figures")
    assert "no tuning section" in text and "No physical-limit OCP result" in text
    assert "figures/tuning.png" not in text and "figures/attitude.png" in text


# ---------------------------------------------------------------- writing

def test_write_report_writes_every_file_atomically(results, tmp_path, monkeypatch, page):
    replaced = []
    real_replace = os.replace

    def spy(src, dst):
        replaced.append((Path(src), Path(dst)))
        real_replace(src, dst)

    monkeypatch.setattr(os, "replace", spy)
    written = write_report(results, tmp_path / "run")
    assert set(written) == {"report.html", "report.md"} | {
        f"figures/{n}.png" for n in ("tuning", "attitude", "position", "commands", "jitter",
                                     "attitude-all", "position-all", "commands-all",
                                     "jitter-all", "burst")} | {"tables/study.csv"} | {
        f"tables/tuning_{q}_{m}.csv" for q in ("zeta", "wd") for m in ("thesis", "exact")}
    assert sorted(dst for _, dst in replaced) == sorted(written.values())
    for src, dst in replaced:
        assert src.parent == dst.parent and src.name != dst.name
    assert not [p for p in (tmp_path / "run").rglob("*") if p.name.endswith(".tmp")]
    md = written["report.md"].read_text()
    for link in re.findall(r"!\[[^\]]*\]\(([^)]+)\)", md):
        assert (tmp_path / "run" / link).read_bytes().startswith(b"\x89PNG")
    assert DATA_URI.sub("", written["report.html"].read_text()) == DATA_URI.sub("", page)


def test_a_failed_write_leaves_the_old_report(results, tmp_path, monkeypatch):
    target = tmp_path / "report.html"
    target.write_text("old")

    def broken(src, dst):
        raise OSError("disk full")

    monkeypatch.setattr(os, "replace", broken)
    with pytest.raises(OSError, match="disk full"):
        write_report(results, tmp_path)
    assert target.read_text() == "old"
    assert [p.name for p in tmp_path.rglob("*") if p.is_file()] == ["report.html"]


# ---------------------------------------------------------------- what a reader sees first

def _grid(quantity: str, unit: str, n: int) -> list[list]:
    """An n x n analogy grid as results.json stores it, one cell in seven without a fit."""
    gains = [0.1 * 1.2 ** i for i in range(n)]
    return [[f"{quantity} [{unit}]: kp_theta [N*m/rad] (rows) \\ kd_theta [N*m*s/rad] "
             "(columns)"] + gains,
            *([kp] + [None if (i + j) % 7 == 0 else kp / (1.0 + kd) for j, kd in
                      enumerate(gains)] for i, kp in enumerate(gains))]


@pytest.fixture(scope="module")
def full_grid(results) -> dict:
    """The fixture with the default study's 40 x 40 grids of every swept quantity."""
    big = copy.deepcopy(results)
    big["tuning"]["tables"] = {
        "zeta": {m: _grid("zeta", "1", 40) for m in ("thesis", "exact")},
        "wd": {m: _grid("wd", "rad/s", 40) for m in ("thesis", "exact")},
        "k_eq": {"exact": _grid("k_eq", "N*m/rad", 40)},
        "c_eq": {"exact": _grid("c_eq", "N*m*s/rad", 40)},
        "i_eq": {"exact": _grid("i_eq", "N*m*s^2/rad", 40)}}
    return big


def test_markdown_leads_with_the_verdict_and_the_comparison(results, markdown):
    headings = re.findall(r"^(#+) (.*)$", markdown, flags=re.MULTILINE)
    assert [text for _, text in headings[:4]] == [
        "Recoil mitigation: design comparison, planar3dof", "Verdict",
        "Requirements and firing rate", "Comparison of designs"]
    assert [level for level, _ in headings[:4]] == ["#", "##", "##", "##"]
    # Then the figures of the response, before the study, the linear model and the tuning.
    order = [text for _, text in headings]
    assert order.index("Response through the shot") < order.index("Study summary")
    assert order.index("Response through the shot") < order.index(
        "Spring-mass-damper analogy (thesis \u00a73.2)")
    text = _md_unescape(markdown)
    first_image = text.index("![")
    assert text.index(results["verdict"]["text"]) < text.index(
        "**Single shot, every design") < first_image


def test_markdown_stays_small_whatever_the_grid(results, full_grid, markdown):
    small = len(markdown.encode())
    big = len(render_markdown(full_grid, figure_dir="figures").encode())
    # 10.5 kB for the fixture, 1.1 kB of it the links to the figures of every design.
    assert small < 11_000
    # Seven 40 x 40 grids wrote 101 kB into report.md; now each grid is one link line.
    assert big < 11_500
    assert big - small < 3 * 300  # three more grids, three more lines


def _read_grid(path: Path) -> list[list]:
    """An analogy grid back from its CSV: the header cell a string, the rest floats or None."""
    with path.open(newline="", encoding="utf-8") as handle:
        rows = list(csv.reader(handle))
    return [[cell if (i, j) == (0, 0) else None if cell == "" else float(cell)
             for j, cell in enumerate(row)] for i, row in enumerate(rows)]


@pytest.mark.parametrize("which, count, shape", [("results", 4, (5, 4)),
                                                 ("full_grid", 7, (41, 41))])
def test_every_swept_grid_is_a_csv_file_equal_to_the_results(request, tmp_path, which, count,
                                                             shape):
    data = request.getfixturevalue(which)
    written = write_report(data, tmp_path)
    grids = {f"tables/tuning_{q}_{m}.csv": grid
             for q, by_method in data["tuning"]["tables"].items()
             for m, grid in by_method.items()}
    assert len(grids) == count and set(grids) < set(written)
    for rel, grid in grids.items():
        assert written[rel] == tmp_path / rel and written[rel].is_file()
        assert _read_grid(written[rel]) == grid  # every float exactly, None as an empty cell
        assert (len(grid), len(grid[0])) == shape


def test_the_study_as_resolved_is_a_csv_file(results, tmp_path):
    write_report(results, tmp_path)
    with (tmp_path / "tables" / "study.csv").open(newline="", encoding="utf-8") as handle:
        header, *rows = list(csv.reader(handle))
    assert header == ["setting", "value"]
    settings = dict(rows)
    assert float(settings["plant_params.m"]) == results["study"]["plant_params"]["m"]
    assert json.loads(settings["scenario.shots"]) == results["study"]["scenario"]["shots"]
    assert settings["launcher.preset"] == results["study"]["launcher"]["preset"]
    assert len(rows) == sum(len(v) if isinstance(v, dict) else 1
                            for v in results["study"].values())


def test_every_link_of_the_written_report_resolves(results, tmp_path):
    written = write_report(results, tmp_path)
    md = written["report.md"].read_text(encoding="utf-8")
    md_links = re.findall(r"\]\(([^)]+)\)", md)
    parsed = _Page(written["report.html"].read_text(encoding="utf-8"))
    csvs = sorted(rel for rel in written if rel.startswith("tables/"))
    assert len(csvs) == 5
    # Each CSV is linked from both reports, the figures from the Markdown.
    assert sorted(link for link in md_links if link.startswith("tables/")) == csvs
    assert sorted(parsed.links) == csvs
    assert sorted(link for link in md_links if link.startswith("figures/")) == sorted(
        rel for rel in written if rel.startswith("figures/"))
    for link in md_links + parsed.links:
        assert (tmp_path / link).is_file(), link


def test_filed_tables_stay_collapsed_on_the_html_page_and_are_only_linked_in_markdown(
        results, page, markdown):
    filed = _filed(results)
    assert "Study as resolved" in filed and len(filed) == 5
    tables = {t["caption"]: t for t in _Page(page).tables}
    assert all(tables[caption]["collapsed"] and len(tables[caption]["rows"]) > 2
               for caption in filed)
    # The Markdown holds a one-line link per filed table, not its rows.
    lines = [line for line in markdown.splitlines() if line.startswith("- [tables/")]
    assert len(lines) == 5
    for caption in filed:
        assert f"**{caption}**" not in _md_unescape(markdown)


# ---------------------------------------------------------------- later scenarios failed

@pytest.fixture
def partial(results, tmp_path) -> dict:
    """A results file whose designs ran the single shot but then failed a later scenario."""
    data = copy.deepcopy(results)
    pid, mpc = data["designs"]["pid_thesis"], data["designs"]["mpc_preview"]
    pid.update(status="failed: burst", error="RuntimeError: burst diverged", burst=None)
    mpc.update(status="failed: jitter 5 ms, burst",
               error="RuntimeError: jitter 5 ms run failed", burst=None)
    del mpc["jitter"]["5"]
    path = tmp_path / "results.json"
    path.write_text(json.dumps(data))
    return json.loads(path.read_text())


def test_report_shows_later_failures_and_draws_the_single_shot(partial, tmp_path):
    written = write_report(partial, tmp_path / "run")
    parsed = _Page(written["report.html"].read_text(encoding="utf-8"))
    rows = {r[0]: r for r in _comparison(parsed.tables)[1:]}
    assert rows["pid_thesis"][2:4] == ["failed: burst", "RuntimeError: burst diverged"]
    assert rows["mpc_preview"][2] == "failed: jitter 5 ms, burst"
    # The single-shot numbers are still there.
    assert rows["mpc_preview"][4:6] == ["0.0123", "3.99"]
    assert rows["pid_thesis"][4] == format_value(
        partial["designs"]["pid_thesis"]["single"]["metrics"]["exit_error_deg"])
    # The response and jitter figures exist; there is no burst pattern to draw.
    assert {"figures/attitude.png", "figures/jitter.png"} <= set(written)
    assert "figures/burst.png" not in written
    md = _md_unescape(written["report.md"].read_text(encoding="utf-8"))
    assert "Not drawn (no trajectory)" in md and "lqr (failed)" in md
    assert "pid_thesis (failed: burst)" in md and "mpc_preview (failed: jitter 5 ms, burst)" in md
    (jitter,) = [t for t in parsed.tables if t["caption"].startswith("Exit error and peak")]
    assert jitter["rows"][2][0] == "mpc_preview" and jitter["rows"][2][4] == MISSING


def test_verdict_sentence_leaves_out_designs_that_failed_later(partial):
    sentence = trade_offs(partial)
    assert "mpc_preview" not in sentence and "pid_thesis" not in sentence
    md = _md_unescape(render_markdown(partial, figure_dir="figures"))
    verdict = md[md.index("## Verdict"):md.index("## Comparison of designs")]
    assert "a later scenario failed" in verdict and "pid_thesis (failed: burst)" in verdict
