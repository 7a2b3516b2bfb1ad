"""What a reader meets first: a verdict of at most three sentences with the best design and its
nearest competitor, the figure of every design against the requirements, time-response figures
of the featured designs only (every design one click away), and the feed-forward section held
against the MPC whose profile it plays."""

from __future__ import annotations

import copy
import re

import numpy as np
import pytest

from recoilctl.report import (Figure, Paragraph, attitude_figure, format_value, jitter_figure,
                              render_html, render_markdown, report_blocks)
from recoilctl.report.standing_figures import standing_figure

REQUIREMENTS = {"exit_tol_deg": 0.05, "station_m": 0.3, "max_tilt_deg": 20.0,
                "recovery_tol_deg": 0.5}
# name: kind, firing interval [s] (None: none up to 8 s), worst exit [deg], station [m],
# tilt [deg], misses; as the default study's full run has them.
DESIGNS = {
    "pid-a": ("pid", 3.708, 1.07, 0.166, 10.3, ["exit error 1.07 deg > 0.05 deg (shot 3)"]),
    "pid-b": ("pid", None, 1.09, 0.256, 8.26, ["exit error 1.09 deg > 0.05 deg (shot 2)"]),
    "lqr": ("lqr", 7.96, 1.79, 0.437, 6.82, ["exit error 1.79 deg > 0.05 deg (shot 2)",
                                             "station excursion 0.437 m > 0.3 m"]),
    "mpc": ("mpc", 0.384, 0.0138, 0.0937, 14.2, []),
    "mpc-aim": ("mpc", None, 0.0125, 31.4, 3.39, ["station excursion 31.4 m > 0.3 m",
                                                  "does not settle within 0.5 deg after the "
                                                  "last shot"]),
    "mpc-no-preview": ("mpc", 1.772, 0.941, 0.116, 16.2,
                       ["exit error 0.941 deg > 0.05 deg (shot 10)"]),
    "cascade": ("cascade", None, 0.0631, 24.3, 6.91, ["exit error 0.0631 deg > 0.05 deg "
                                                      "(shot 2)",
                                                      "station excursion 24.3 m > 0.3 m"]),
    "cascade-lqr": ("cascade", None, 0.156, 37.4, 4.74,
                    ["exit error 0.156 deg > 0.05 deg (shot 3)",
                     "station excursion 37.4 m > 0.3 m"]),
    "cascade-ff": ("cascade-ff", None, 0.0475, 39.7, 0.639,
                   ["station excursion 39.7 m > 0.3 m"]),
}
# Single-shot and trigger-delay peak deviations [deg] (nominal, 1, 2, 5 ms) of the designs
# the feed-forward section compares; exit errors [deg] likewise.
PEAKS = {"cascade": (6.90, 6.81, 6.73, 6.86), "cascade-ff": (0.599, 0.612, 0.585, 0.560),
         "mpc": (14.2, 14.8, 14.9, 15.1), "mpc-aim": (0.597, 0.601, 0.575, 0.548)}
EXITS = {"cascade-ff": (0.0124, 0.0186, 0.0578, 0.196), "mpc": (0.0138, 0.0059, 0.0017, 0.0016),
         "mpc-aim": (0.0125, 0.0181, 0.0563, 0.190)}
OCP_INTERVAL = 0.296


def _firing(interval: float | None) -> dict:
    if interval is None:
        return {"interval_s": None, "rate_hz": None, "bracket_s": [8.0, None], "shots": 10,
                "evaluations": []}
    return {"interval_s": interval, "rate_hz": 1.0 / interval,
            "bracket_s": [interval - 0.008, interval], "shots": 10, "evaluations": []}


@pytest.fixture(scope="module")
def ranked(results) -> dict:
    """The fixture as a full run of the default study: every family, the requirements, a
    firing search and a burst per design, an unstable design, and the verdict's ranking."""
    data = copy.deepcopy(results)
    template = data["designs"]["pid_thesis"]
    designs = {}
    for name, (kind, interval, exit_deg, station, tilt, misses) in DESIGNS.items():
        d = copy.deepcopy(template)
        d.update(kind=kind, status="ok", firing=_firing(interval),
                 burst={"requirements": {"meets": not misses, "misses": misses,
                                         "exit_error_deg": exit_deg,
                                         "station_excursion_m": station, "max_tilt_deg": tilt,
                                         "recovered": True},
                        "peak_station_excursion_m": station, "max_tilt_deg": tilt})
        if name in PEAKS:
            exits = EXITS.get(name, (0.0478,) * 4)
            d["single"]["metrics"].update(peak_deviation_deg=PEAKS[name][0],
                                          exit_error_deg=exits[0])
            d["jitter"] = {k: {"peak_deviation_deg": p, "exit_error_deg": e}
                           for k, p, e in zip("0125", PEAKS[name], exits)}
        designs[name] = d
    designs["cascade-ff"]["gain_table"]["extra"] = {
        "mapping": {"from": "pid-a", "baseline": "cascade"},
        "feedforward_source": {"reference": "mpc", "hold": "aim", "horizon": 60,
                               "jitter_s": 0.0, "post_s": 0.6}}
    unstable = copy.deepcopy(data["designs"]["lqr"])
    unstable.update(kind="pid", status="unstable", error="UnstableError: poles")
    designs["pid-unstable"] = unstable
    data["designs"] = designs
    data["study"]["requirements"] = dict(REQUIREMENTS)
    data["ocp"]["firing"] = {"interval_s": OCP_INTERVAL, "bracket_s": [0.28, OCP_INTERVAL],
                             "shots": 3}
    misses = {n: v[-1] for n, v in DESIGNS.items() if v[-1]}
    misses["pid-unstable"] = ["the closed loop is unstable"]
    # The verdict as the main job writes it: one paragraph naming every design's miss.
    data["verdict"] = {
        "best": "mpc", "ranking": ["mpc"], "misses": misses,
        "text": "mpc meets every requirement (exit error <= 0.05 deg at every shot, within "
                "0.3 m of the station, tilt <= 20 deg, settled within 0.5 deg after the burst) "
                "with the shortest firing interval, 0.384 s (2.60 shots/s); over the burst its "
                "worst exit error is 0.014 deg, it stays within 0.094 m of the station and "
                "tilts at most 14.2 deg. Missing them: " + "; ".join(
                    f"{n}: {m[0]}" for n, m in misses.items()) + "."}
    return data


def _verdict(data: dict) -> str:
    (para,) = [b for b in report_blocks(data) if isinstance(b, Paragraph) and b.verdict]
    return para.text


def _sentences(text: str) -> list[str]:
    return re.split(r"(?<=[.!?])\s+", text.strip())


# ---------------------------------------------------------------- the verdict

def test_verdict_names_the_best_design_and_its_nearest_competitor_in_three_sentences(ranked):
    text = _verdict(ranked)
    sentences = _sentences(text)
    assert len(sentences) <= 3
    best, rival = ranked["designs"]["mpc"], ranked["designs"]["mpc-no-preview"]
    # The best: the only design that meets every requirement, with its figures.
    assert sentences[0].startswith("mpc meets every requirement")
    for value in (0.384, 1.0 / 0.384, 0.0138, 0.0937, 14.2):
        assert format_value(value) in sentences[0]
    assert sentences[0] == (
        "mpc meets every requirement with the shortest firing interval, 0.384 s (2.60 "
        "shots/s); over the requirement burst: worst exit error 0.0138 deg, 0.0937 m from "
        "the station, tilt 14.2 deg.")
    assert best["firing"]["interval_s"] == 0.384
    # The nearest competitor: of those that miss, the shortest firing interval (1.772 s; the
    # next are pid-a's 3.708 s and lqr's 7.96 s), with its figures and its miss.
    check = rival["burst"]["requirements"]
    assert "nearest competitor, mpc-no-preview," in sentences[1]
    for value in (rival["firing"]["interval_s"], 1.772 / 0.384, check["exit_error_deg"],
                  check["station_excursion_m"], check["max_tilt_deg"]):
        assert format_value(value) in sentences[1]
    assert "1.77 s (4.61 times mpc's)" in sentences[1]
    assert check["misses"][0] in sentences[1]
    # The rest in one count: the eight other designs, none of them meeting.
    assert sentences[2].startswith("8 other designs miss at least one requirement")
    assert len(ranked["designs"]) - 2 == 8


def test_without_a_best_design_the_verdict_names_the_nearest_two(ranked):
    data = copy.deepcopy(ranked)
    data["verdict"].update(best=None, ranking=[])
    data["verdict"]["misses"]["mpc"] = ["does not settle within 0.5 deg after the last shot"]
    sentences = _sentences(_verdict(data))
    assert len(sentences) == 3
    assert sentences[0].startswith("No design meets every requirement (exit error at most "
                                   "0.0500 deg at every shot, within 0.300 m of the station")
    # Ranked by firing interval: mpc (0.384 s), then mpc-no-preview (1.772 s).
    assert sentences[1].startswith("The nearest, mpc, has a firing interval of 0.384 s;")
    assert sentences[1].endswith("falls short on one: does not settle within 0.5 deg after "
                                 "the last shot.")
    assert sentences[2].startswith("Next comes mpc-no-preview, which has a firing interval of "
                                   "1.77 s (4.61 times mpc's)")


# ---------------------------------------------------------------- the figure under it

def _points(ax, gids: tuple[str, ...]) -> dict[int, float]:
    """x of every point of the collections ``gids``, by row."""
    out = {}
    for c in ax.collections:
        if c.get_gid() in gids:
            for x, y in c.get_offsets():
                assert int(y) not in out
                out[int(y)] = float(x)
    return out


def test_standing_figure_places_every_design_at_its_own_values(ranked):
    fig = standing_figure(ranked)
    interval_ax, exit_ax, station_ax, tilt_ax = fig.axes
    rows = [t.get_text() for t in interval_ax.get_yticklabels()]
    # The verdict's order: the best; those with a firing interval, shortest first; then those
    # without, by how many requirements they miss, then by worst exit error. The unstable
    # design has no burst to place.
    assert rows == ["mpc", "mpc-no-preview", "pid-a", "lqr", "cascade-ff", "pid-b", "mpc-aim",
                    "cascade", "cascade-lqr"]
    designs = ranked["designs"]
    found = _points(interval_ax, ("interval",))
    assert found == {i: designs[n]["firing"]["interval_s"] for i, n in enumerate(rows)
                     if designs[n]["firing"]["interval_s"] is not None}
    # A design without an interval sits at the longest interval searched, 8 s.
    assert _points(interval_ax, ("no-interval",)) == {
        i: 8.0 for i, n in enumerate(rows) if designs[n]["firing"]["interval_s"] is None}
    for ax, key, bound in ((exit_ax, "exit_error_deg", 0.05),
                           (station_ax, "station_excursion_m", 0.3),
                           (tilt_ax, "max_tilt_deg", 20.0)):
        values = {i: designs[n]["burst"]["requirements"][key] for i, n in enumerate(rows)}
        assert _points(ax, ("within",)) == {i: v for i, v in values.items() if v <= bound}
        assert _points(ax, ("beyond",)) == {i: v for i, v in values.items() if v > bound}
        (line,) = [ln for ln in ax.get_lines() if ln.get_gid() == "requirement"]
        np.testing.assert_array_equal(line.get_xdata(), [bound, bound])
    (limit,) = [ln for ln in interval_ax.get_lines() if ln.get_gid() == "limit"]
    np.testing.assert_array_equal(limit.get_xdata(), [OCP_INTERVAL, OCP_INTERVAL])
    assert interval_ax.get_legend() is None and not fig.legends


def test_the_figure_follows_the_verdict_and_names_what_it_leaves_out(ranked):
    blocks = report_blocks(ranked)
    names = [type(b).__name__ for b in blocks[:4]]
    assert names == ["Heading", "Heading", "Paragraph", "Figure"]
    assert blocks[3].name == "standing" and "pid-unstable (unstable)" in blocks[3].caption


# ---------------------------------------------------------------- the time responses

FEATURED = ["pid-a", "lqr", "mpc", "cascade"]
"""The verdict's design mpc, the best PID (pid-a: a firing interval, pid-b none), the only LQR,
and the best cascade (cascade and cascade-lqr miss two each; cascade aims better)."""


def test_time_figures_draw_the_verdicts_design_and_the_best_of_each_family(ranked):
    (ax,) = attitude_figure(ranked).axes
    labels = [ln.get_label() for ln in ax.get_lines() if ln.get_gid() != "shot"]
    assert labels == FEATURED + ["OCP limit"]
    (legend,) = attitude_figure(ranked).legends
    assert [t.get_text() for t in legend.get_texts()] == FEATURED + ["shot fired", "OCP limit"]
    for panel in jitter_figure(ranked).axes:
        assert [ln.get_label() for ln in panel.get_lines()] == FEATURED
    # The figure of every design draws every one whose single shot has a trajectory.
    (every,) = attitude_figure(ranked, every=True).axes
    drawn = [ln.get_label() for ln in every.get_lines() if ln.get_label() in ranked["designs"]]
    assert drawn == list(DESIGNS)


def test_every_design_is_one_click_away(ranked):
    page = render_html(ranked)
    for name in ("attitude", "position", "commands", "jitter"):
        folded = re.search(rf'<details><summary>([^<]*)</summary><figure id="fig-{name}-all">',
                           page)
        assert folded and folded.group(1).endswith(f"of all {len(DESIGNS)} designs")
        assert f'<figure id="fig-{name}">' in page.replace("<details>", "")
    md = render_markdown(ranked, figure_dir="figures")
    assert re.search(r"^- \[Attitude of all 9 designs\]\(figures/attitude-all\.png\): ", md,
                     re.MULTILINE)
    (caption,) = [b.caption for b in report_blocks(ranked)
                  if isinstance(b, Figure) and b.name == "attitude"]
    assert ("of mpc (the verdict's design), pid-a (best PID), lqr (best LQR) and cascade "
            "(best cascade)") in caption


# ---------------------------------------------------------------- the feed-forward section

def test_feedforward_is_compared_with_the_mpc_whose_profile_it_plays(ranked):
    (table,) = [b for b in report_blocks(ranked)
                if getattr(b, "table_id", None) == "feedforward-cascade-ff"]
    assert table.header == ("scenario", "cascade", "cascade-ff", "mpc-aim", "MPC benefit kept",
                            "cascade-ff / mpc-aim", "cascade-ff exit error [deg]",
                            "mpc-aim exit error [deg]")
    labels = ["nominal"] + [f"trigger delay up to {k} ms" for k in "125"]
    expected = []
    for i, label in enumerate(labels):
        base, ff, aim = PEAKS["cascade"][i], PEAKS["cascade-ff"][i], PEAKS["mpc-aim"][i]
        expected.append(tuple(format_value(v) for v in (
            label, base, ff, aim, (base - ff) / (base - aim), ff / aim,
            EXITS["cascade-ff"][i], EXITS["mpc-aim"][i])))
    assert table.rows == tuple(expected)
    # Nominally the feed-forward keeps all but 0.03 % of the aim-hold MPC's benefit; held
    # against the station-keeping mpc (peak 14.2 deg) the share would be negative.
    assert table.rows[0][4] == "1.000"
    assert (6.90 - 0.599) / (6.90 - 14.2) < 0


def test_the_command_line_prints_the_reports_verdict(ranked, capsys, tmp_path):
    """``recoilctl run`` prints the report's verdict (its two first sentences word for word),
    not the results' paragraph that lists every design's misses, and says where to look for
    the rest in the terminal's words."""
    from recoilctl.cli import text

    text.run(ranked, tmp_path)
    printed = capsys.readouterr().out.splitlines()
    report = _sentences(_verdict(ranked))
    (line,) = [ln for ln in printed if ln.startswith("mpc meets every requirement")]
    said = _sentences(line)
    assert said[:2] == report[:2] and len(said) == 3
    assert said[2] == ("8 other designs miss at least one requirement (the table above says "
                       "which meet them; the report lists every miss).")
    assert ranked["verdict"]["text"] not in printed
