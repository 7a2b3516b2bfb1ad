"""The comparison report: self-contained HTML, the same content in Markdown, tables equal to the
metrics, failed designs listed, figures that show what they claim, atomic writes."""

from __future__ import annotations

import base64
import html
import copy
import json
import os
import re
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest
from matplotlib.patches import Circle

from recoilctl.validate import figures as figs
from recoilctl.validate.figures import MISSING, SHOT_GID, format_value
from recoilctl.validate.report import (comparison_columns, comparison_rows, render_figures,
                                       render_html, render_markdown, trade_offs,
                                       write_report)

DATA = Path(__file__).parent / "data" / "results_small.json"
DATA_URI = re.compile(r"data:image/png;base64,[A-Za-z0-9+/=]+")


@pytest.fixture(scope="module")
def results() -> dict:
    return json.loads(DATA.read_text())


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
        self._cell: list[str] | None = None
        self._caption: list[str] | None = None
        self._figcaption: list[str] | None = None
        self.feed(text)

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag == "table":
            self.tables.append({"id": a.get("id"), "caption": "", "rows": []})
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
        if tag in ("td", "th"):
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


# ---------------------------------------------------------------- number format

@pytest.mark.parametrize("value, text", [
    (0.047829, "0.0478"), (10.343, "10.3"), (1455.14, "1455"), (0.05, "0.0500"),
    (-2.5728, "-2.57"), (20000.0, "2.00e+04"), (0.00059285, "5.93e-04"), (0.0, "0"),
    (-0.0, "0"), (5, "5"), (True, "yes"), (False, "no"), (None, "\u2014"), ("ok", "ok")])
def test_number_format_has_three_significant_digits(value, text):
    assert format_value(value) == text


# ---------------------------------------------------------------- self-contained HTML

def test_every_image_is_an_embedded_png_with_a_caption(page, pngs):
    parsed = _Page(page)
    assert parsed.images and len(parsed.images) == len(pngs) == 6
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


def test_markdown_has_the_same_tables_and_captions_as_the_html(page, markdown, pngs):
    html_tables = {t["caption"]: t["rows"] for t in _Page(page).tables}
    assert _md_tables(markdown) == html_tables
    assert len(html_tables) >= 12
    captions = [f["caption"] for f in _Page(page).figures]
    md_captions = [_md_unescape(line[1:-1]) for line in markdown.splitlines()
                   if line.startswith("*") and not line.startswith("**")]
    assert md_captions == captions
    links = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", markdown)
    assert links == [f"figures/{name}.png" for name in pngs]


def test_markdown_without_a_figure_dir_embeds_the_figures(results, pngs):
    text = render_markdown(results, figures=pngs)
    uris = re.findall(r"!\[[^\]]*\]\((data:image/png;base64,[^)]+)\)", text)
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


# ---------------------------------------------------------------- figures

def _design_lines(ax, results):
    return [ln for ln in ax.get_lines() if ln.get_label() in results["designs"]]


def _shot_lines(ax):
    return [ln for ln in ax.get_lines() if ln.get_gid() == SHOT_GID]


def test_attitude_figure_one_line_per_design_and_the_shot_marked(results):
    fig = figs.attitude_figure(results)
    (ax,) = fig.axes
    assert ax.get_ylabel() == "theta [deg]" and ax.get_xlabel() == "time [s]"
    lines = _design_lines(ax, results)
    assert [ln.get_label() for ln in lines] == ["pid_thesis", "mpc_preview"]
    traj = results["designs"]["pid_thesis"]["single"]["trajectory"]
    np.testing.assert_allclose(lines[0].get_ydata(), np.degrees(traj["states"]["theta"]),
                               rtol=1e-12)
    (shot,) = _shot_lines(ax)
    assert shot.get_xdata()[0] == traj["shots"][0]["fired"]
    assert [ln for ln in ax.get_lines() if ln.get_label() == "OCP limit"]


@pytest.mark.parametrize("builder, labels", [
    (figs.position_figure, ["x [m]", "y [m]"]), (figs.commands_figure, ["F1 [N]", "F2 [N]"])])
def test_planar_time_figures_label_every_signal_with_its_unit(results, builder, labels):
    fig = builder(results)
    assert [ax.get_ylabel() for ax in fig.axes] == labels
    assert fig.axes[-1].get_xlabel() == "time [s]"
    for ax in fig.axes:
        assert len(_design_lines(ax, results)) == 2 and len(_shot_lines(ax)) == 1


def test_units_default_when_the_trajectory_has_none(results):
    bare = copy.deepcopy(results)
    for traj in figs.trajectories(bare).values():
        del traj["units"]
    assert [ax.get_ylabel() for ax in figs.position_figure(bare).axes] == ["x [m]", "y [m]"]
    # The command unit follows from the effort key the metrics carry (N^2*s -> N).
    assert [ax.get_ylabel() for ax in figs.commands_figure(bare).axes] == ["F1 [N]", "F2 [N]"]
    for design in bare["designs"].values():
        if design["single"]:
            metrics = design["single"]["metrics"]
            metrics["control_effort_rad4_s3"] = metrics.pop("control_effort_N2s")
    assert figs.command_unit(bare) == "rad^2/s^2"


def _quad(results: dict) -> dict:
    """The fixture as a three-axis plant with two shots."""
    quad = copy.deepcopy(results)
    for design in quad["designs"].values():
        if not design["single"]:
            continue
        traj = design["single"]["trajectory"]
        st, n = traj["states"], len(traj["t"])
        traj["states"] = {"x": st["x"], "y": st["y"], "z": [0.0] * n, "phi": st["theta"],
                          "theta": st["theta"], "psi": [0.0] * n}
        traj["controls"] = {f"gamma{i}": traj["controls"]["F1"] for i in range(1, 5)}
        traj["units"] = {"x": "m", "y": "m", "z": "m", "phi": "rad", "theta": "rad",
                         "psi": "rad"} | {f"gamma{i}": "rad^2/s^2" for i in range(1, 5)}
        traj["shots"].append(dict(traj["shots"][0], commanded=1.0, fired=1.0))
    return quad


def test_three_axis_figures(results):
    quad = _quad(results)
    att = figs.attitude_figure(quad)
    assert [ax.get_ylabel() for ax in att.axes] == ["phi [deg]", "theta [deg]", "psi [deg]"]
    assert [len(_shot_lines(ax)) for ax in att.axes] == [2, 2, 2]
    assert [ax.get_ylabel() for ax in figs.position_figure(quad).axes] \
        == ["x [m]", "y [m]", "z [m]"]
    cmd = figs.commands_figure(quad)
    assert [ax.get_ylabel() for ax in cmd.axes] == [f"gamma{i} [rad^2/s^2]" for i in range(1, 5)]
    assert all(len(_design_lines(ax, quad)) == 2 for ax in cmd.axes)


def test_unstable_design_does_not_set_the_scale(results):
    diverged = copy.deepcopy(results)
    mpc = diverged["designs"]["mpc_preview"]
    mpc["status"] = "unstable"
    theta = mpc["single"]["trajectory"]["states"]["theta"]
    mpc["single"]["trajectory"]["states"]["theta"] = [v + 100.0 * i for i, v in
                                                      enumerate(theta)]
    diverged["ocp"] = None
    (ax,) = figs.attitude_figure(diverged).axes
    stable = np.degrees(results["designs"]["pid_thesis"]["single"]["trajectory"]["states"]
                        ["theta"])
    lo, hi = ax.get_ylim()
    assert lo <= stable.min() and hi >= stable.max() and hi < 2 * stable.max()
    assert _design_lines(ax, diverged)[1].get_linestyle() == "--"


def test_jitter_figure_plots_both_metrics_against_jitter(results):
    fig = figs.jitter_figure(results)
    left, right = fig.axes
    assert left.get_xlabel() == right.get_xlabel() == "trigger jitter [ms]"
    assert (left.get_ylabel(), right.get_ylabel()) == ("exit error [deg]",
                                                       "peak deviation [deg]")
    for ax, key in ((left, "exit_error_deg"), (right, "peak_deviation_deg")):
        lines = _design_lines(ax, results)
        assert [ln.get_label() for ln in lines] == ["pid_thesis", "mpc_preview"]
        for ln in lines:
            runs = results["designs"][ln.get_label()]["jitter"]
            np.testing.assert_array_equal(ln.get_xdata(), [0.0, 1.0, 2.0, 5.0])
            np.testing.assert_array_equal(ln.get_ydata(), [runs[k][key] for k in "0125"])


def test_burst_figure_shows_every_hit_the_cep_and_the_aim(results):
    fig = figs.burst_figure(results)
    axes = [ax for ax in fig.axes if ax.get_visible()]
    assert len(axes) == 2
    for ax, name in zip(axes, ("pid_thesis", "mpc_preview")):
        burst = results["designs"][name]["burst"]
        m = burst["metrics"]
        (hits,) = [c for c in ax.collections if c.get_gid() == "hits"]
        np.testing.assert_allclose(hits.get_offsets(), burst["points"], rtol=1e-12)
        assert len(burst["points"]) == 10
        (cep,) = [p for p in ax.patches if isinstance(p, Circle)]
        assert cep.get_radius() == m["cep_m"]
        assert cep.center == (m["mpi_horizontal_m"], m["mpi_vertical_m"])
        (aim,) = [ln for ln in ax.get_lines() if ln.get_label() == "aim point"]
        assert (aim.get_xdata()[0], aim.get_ydata()[0]) == (0.0, 0.0)
        assert (ax.get_xlabel(), ax.get_ylabel()) == ("horizontal [m]", "vertical [m]")
        assert format_value(m["accuracy_offset_deg"]) in ax.get_title()
        assert format_value(m["precision_max_spread_deg"]) in ax.get_title()


def test_tuning_heat_maps_are_the_tables(results):
    fig = figs.tuning_figure(results)
    maps = [ax for ax in fig.axes if ax.collections and ax.get_xlabel()]
    assert len(maps) == 4
    tables = results["tuning"]["tables"]
    for ax, (q, method) in zip(maps, [("zeta", "thesis"), ("zeta", "exact"),
                                      ("wd", "thesis"), ("wd", "exact")]):
        assert ax.get_xlabel() == "kd_theta [N*m*s/rad]"
        assert ax.get_ylabel() == "kp_theta [N*m/rad]"
        assert q in ax.get_title() and method in ax.get_title()
        shown = ax.collections[0].get_array()
        table = np.array([[np.nan if v is None else v for v in row[1:]]
                          for row in tables[q][method][1:]])
        np.testing.assert_array_equal(np.ma.getmaskarray(shown).reshape(table.shape),
                                      np.isnan(table))
        np.testing.assert_allclose(np.ma.filled(shown, np.nan).reshape(table.shape), table,
                                   rtol=1e-12)
    colorbars = [ax.get_ylabel() for ax in fig.axes if ax not in maps]
    assert colorbars == ["zeta [1]", "zeta [1]", "wd [rad/s]", "wd [rad/s]"]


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
                                     "burst")}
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
