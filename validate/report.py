"""The comparison report of a run, rebuilt from ``results.json`` alone, as HTML and Markdown.

The report is one list of blocks (headings, paragraphs, tables, figures) rendered twice, so
``report.html`` and ``report.md`` hold the same tables, numbers and captions. Every number comes
from the results, formatted by :func:`~recoilctl.validate.figures.format_value` (three
significant digits, null as an em dash); nothing is recomputed here, the trade-off sentence
only names the designs with the best value of a column and quotes it.

Figures: the HTML embeds each as a base64 PNG ``data:`` URI (one self-contained file, no
external URL, opens offline). The Markdown links ``<figure_dir>/<name>.png`` files when given a
``figure_dir`` (what :func:`write_report` does: ``figures/`` next to ``report.md``, since many
Markdown viewers drop ``data:`` images) and embeds the same data URIs without one.
"""

from __future__ import annotations

import base64
import html
import os
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Iterable, Mapping

from matplotlib.figure import Figure

from recoilctl.design.export import write_atomic
from recoilctl.validate.figures import (attitude_figure, burst_designs, burst_figure,
                                        commands_figure, format_value, jitter_figure,
                                        png_bytes, position_figure, table_axes, trajectories,
                                        tuning_figure)

FIGURE_DIR = "figures"
"""Folder, next to ``report.md``, of the Markdown report's PNG figures."""
TRADE_OFFS = (("exit_error_deg", "best aim at exit", "deg"),
              ("peak_deviation_deg", "smallest peak deviation", "deg"),
              ("recovery_time_s", "fastest recovery", "s"),
              ("peak_position_excursion_m", "smallest position excursion", "m"))
"""Columns of the trade-off sentence: key, phrase, unit (smallest value is best)."""
_METRIC_COLUMNS = (("exit_error_deg", "exit error [deg]"),
                   ("peak_deviation_deg", "peak deviation [deg]"),
                   ("recovery_time_s", "recovery time [s]"),
                   ("peak_position_excursion_m", "peak position excursion [m]"))
_STAT_COLUMNS = (("solve_time_median_us", "MPC solve median [us]"),
                 ("solve_time_p99_us", "MPC solve p99 [us]"),
                 ("fallbacks", "MPC fallbacks"))
_EFFORT_PREFIX = "control_effort_"
_EFFORT_UNITS = {"N2s": "N^2*s", "rad4_s3": "rad^4/s^3"}
"""Effort units by key suffix (:func:`recoilctl.validate.metrics.effort_key`)."""
_BURST_COLUMNS = (("status", "status"), ("accuracy_offset_deg", "accuracy offset [deg]"),
                  ("accuracy_elevation_deg", "accuracy elevation [deg]"),
                  ("accuracy_azimuth_deg", "accuracy azimuth [deg]"),
                  ("precision_max_spread_deg", "precision, max spread [deg]"),
                  ("precision_2sigma_deg", "precision, 2 sigma [deg]"), ("cep_m", "CEP [m]"),
                  ("mpi_offset_m", "MPI offset [m]"), ("n_shots", "shots"),
                  ("target_distance_m", "target distance [m]"))
MISSING_TEXT = format_value(None)
"""How a missing value reads in running text."""
_CSS = """
body{font-family:system-ui,-apple-system,"Segoe UI",sans-serif;max-width:72rem;margin:2rem auto;
padding:0 1rem;color:#1b1b1b;line-height:1.45}
h1{border-bottom:2px solid #444;padding-bottom:.3rem}
h2{margin-top:2.2rem;border-bottom:1px solid #bbb}
table{border-collapse:collapse;margin:.8rem 0;font-size:.88rem}
caption{caption-side:top;text-align:left;font-weight:600;padding:.3rem 0}
th,td{border:1px solid #ccc;padding:.25rem .5rem;text-align:right;vertical-align:top}
th{background:#f0f0f0}td:first-child,th:first-child,td.text{text-align:left}
details{margin:.6rem 0}summary{cursor:pointer;font-weight:600}
figure{margin:1.2rem 0}figure img{max-width:100%;height:auto;border:1px solid #ddd}
figcaption{font-style:italic;font-size:.9rem;color:#333;margin-top:.3rem}
.verdict{background:#f4f8ff;border-left:4px solid #3366aa;padding:.6rem 1rem}
"""


@dataclass(frozen=True)
class _Heading:
    level: int
    text: str


@dataclass(frozen=True)
class _Text:
    text: str
    verdict: bool = False


@dataclass(frozen=True)
class _Table:
    caption: str
    header: tuple[str, ...]
    rows: tuple[tuple[str, ...], ...]
    table_id: str | None = None
    collapsed: bool = False


@dataclass(frozen=True)
class _Figure:
    name: str
    caption: str


_Block = _Heading | _Text | _Table | _Figure


def _table(caption: str, header: Iterable[str], rows: Iterable[Iterable[Any]], *,
           table_id: str | None = None, collapsed: bool = False) -> _Table:
    """A table whose cells are formatted values (strings pass through)."""
    return _Table(caption, tuple(header), tuple(tuple(format_value(v) for v in r) for r in rows),
                  table_id, collapsed)


def _cell(value: Any) -> str:
    """A scalar, list or dictionary as the text of one cell."""
    if isinstance(value, list):
        return "[" + ", ".join(_cell(v) for v in value) + "]"
    if isinstance(value, Mapping):
        return "{" + ", ".join(f"{k}: {_cell(v)}" for k, v in value.items()) + "}"
    return format_value(value)


def _flatten(data: Any, prefix: str = "") -> list[tuple[str, str]]:
    """Nested dictionaries as ``(a.b.c, cell)`` rows; lists stay in one cell."""
    if isinstance(data, Mapping) and data:
        out = []
        for key, value in data.items():
            out += _flatten(value, f"{prefix}.{key}" if prefix else str(key))
        return out
    return [(prefix, _cell(data))]


def _polynomial(coeffs: list[float], var: str = "s") -> str:
    """``0.459 s^3 + 22.9 s^2 - 291 s + 1455`` (highest power first)."""
    order = len(coeffs) - 1
    terms = []
    for i, c in enumerate(coeffs):
        if c == 0.0:
            continue
        power = order - i
        body = format_value(abs(float(c))) + ("" if power == 0 else
                                              f" {var}" if power == 1 else f" {var}^{power}")
        sign = "-" if c < 0 else "+"
        terms.append((sign, body))
    if not terms:
        return "0"
    first = ("-" if terms[0][0] == "-" else "") + terms[0][1]
    return " ".join([first] + [f"{s} {b}" for s, b in terms[1:]])


# ---------------------------------------------------------------- comparison table as data

def _effort_keys(results: Mapping[str, Any]) -> list[str]:
    keys: dict[str, None] = {}
    for design in results["designs"].values():
        metrics = ((design.get("single") or {}).get("metrics")) or {}
        keys.update({k: None for k in metrics if k.startswith(_EFFORT_PREFIX)})
    return list(keys)


def comparison_columns(results: Mapping[str, Any]) -> list[tuple[str, str]]:
    """``(key, header)`` of every column of the comparison table, in order.

    The keys are those of :func:`comparison_rows`: ``design``, ``kind``, ``status``, ``error``,
    the single-shot metrics (``exit_error_deg``, ``peak_deviation_deg``, ``recovery_time_s``,
    ``peak_position_excursion_m``, each ``control_effort_<unit>`` key present,
    ``saturation_time_s``), the controller's run statistics (``solve_time_median_us``,
    ``solve_time_p99_us``, ``fallbacks``) and ``ocp_gap``.
    """
    suffixes = {k: k.removeprefix(_EFFORT_PREFIX) for k in _effort_keys(results)}
    effort = [(k, f"control effort [{_EFFORT_UNITS.get(u, u)}]") for k, u in suffixes.items()]
    return ([("design", "design"), ("kind", "kind"), ("status", "status"), ("error", "error")]
            + list(_METRIC_COLUMNS) + effort + [("saturation_time_s", "saturation [s]")]
            + list(_STAT_COLUMNS) + [("ocp_gap", "gap to OCP limit [1]")])


def comparison_rows(results: Mapping[str, Any]) -> list[dict[str, Any]]:
    """The comparison table as data: one dictionary per design, keys in column order.

    Metric values are ``results["designs"][name]["single"]["metrics"][key]`` unchanged (so they
    equal ``metrics.json``), the run statistics come from the design's ``controller_stats``
    (else the metrics' ``controller``), ``ocp_gap`` from the design. A failed design is a row
    of its kind, status and error with every number None.
    """
    columns = [key for key, _ in comparison_columns(results)]
    rows = []
    for name, design in results["designs"].items():
        metrics = ((design.get("single") or {}).get("metrics")) or {}
        stats = design.get("controller_stats")
        stats = (metrics.get("controller") if stats is None else stats) or {}
        source = {"design": name, "kind": design.get("kind"), "status": design.get("status"),
                  "error": design.get("error"), "ocp_gap": design.get("ocp_gap")}
        row = {}
        for key in columns:
            if key in source:
                row[key] = source[key]
            elif key in dict(_STAT_COLUMNS):
                row[key] = stats.get(key)
            else:
                row[key] = metrics.get(key)
        rows.append(row)
    return rows


def trade_offs(results: Mapping[str, Any]) -> str:
    """One sentence naming, among the designs with status ``ok``, the best in each of
    :data:`TRADE_OFFS` with its value as the table shows it."""
    rows = [r for r in comparison_rows(results) if r["status"] == "ok"]
    parts = []
    for key, phrase, unit in TRADE_OFFS:
        have = [r for r in rows if r.get(key) is not None]
        if not have:
            parts.append(f"{phrase}: no design has a value")
            continue
        best = min(r[key] for r in have)
        names = ", ".join(r["design"] for r in have if r[key] == best)
        parts.append(f"{phrase}: {names} ({format_value(best)} {unit})")
    return "Trade-offs from the comparison table: " + "; ".join(parts) + "."


# ---------------------------------------------------------------- the report's content

def _study_blocks(results: Mapping[str, Any]) -> list[_Block]:
    study = results.get("study") or {}
    listing = ", ".join(f"{name} ({d.get('kind')}, {d.get('status')})"
                        for name, d in results["designs"].items())
    blocks: list[_Block] = [
        _Heading(2, "Study summary"),
        _Text(f"Study {study.get('source', MISSING_TEXT)}, plant "
              f"{study.get('plant', MISSING_TEXT)}. Designs compared: {listing}."),
        _table("Study as resolved", ("setting", "value"), _flatten(study), collapsed=True)]
    if results.get("versions"):
        blocks.append(_table("Software versions", ("package", "version"),
                             _flatten(results["versions"])))
    return blocks


def _linear_blocks(results: Mapping[str, Any]) -> list[_Block]:
    linear = results.get("linear")
    blocks: list[_Block] = [_Heading(2, "Linear analysis")]
    if not linear:
        return blocks + [_Text("The results hold no linear analysis.")]
    if linear.get("states"):
        blocks.append(_Text("Linearised about the trim; states: "
                            + ", ".join(linear["states"]) + "."))
    blocks.append(_table("Poles of the linear model",
                         ("real part [1/s]", "imaginary part [rad/s]"),
                         linear.get("poles", ())))
    tfs = linear.get("transfer_functions", ())
    live = [tf for tf in tfs if any(c != 0 for c in tf["full"]["num"])]

    def channel(tf: Mapping[str, Any]) -> str:
        return f"{tf['input']} \u2192 {tf['output']}"

    zero = [channel(tf) for tf in tfs if not any(c != 0 for c in tf["full"]["num"])]

    blocks.append(_table("Transfer functions, minimal form (numerator / denominator in s)",
                         ("channel", "numerator", "denominator"),
                         ((channel(tf), _polynomial(tf["minimal"]["num"]),
                           _polynomial(tf["minimal"]["den"])) for tf in live)))
    blocks.append(_table("Transfer functions, full form (before cancellation)",
                         ("channel", "numerator", "denominator"),
                         ((channel(tf), _polynomial(tf["full"]["num"]),
                           _polynomial(tf["full"]["den"])) for tf in live), collapsed=True))
    if zero:
        blocks.append(_Text("Identically zero channels: " + ", ".join(zero) + "."))

    def fit(tf: Mapping[str, Any], kind: str, keys: tuple[str, ...]) -> list[Any]:
        return [(tf.get(kind) or {}).get(k) for k in keys]

    blocks.append(_table(
        "Second-order fits, Eq. (3.10), against the exact dominant pole pair",
        ("channel", "fit gain K", "fit wn [rad/s]", "fit zeta [1]", "fit wd [rad/s]",
         "fit error [1]", "dominant gain K", "dominant wn [rad/s]", "dominant zeta [1]",
         "dominant wd [rad/s]", "note"),
        ([channel(tf)] + fit(tf, "second_order", ("gain", "wn", "zeta", "wd", "fit_error"))
         + fit(tf, "dominant", ("gain", "wn", "zeta", "wd"))
         + [tf.get("second_order_note")] for tf in live)))
    return blocks


def _tuning_blocks(results: Mapping[str, Any]) -> list[_Block]:
    tuning = results.get("tuning")
    blocks: list[_Block] = [_Heading(2, "Spring-mass-damper analogy (thesis §3.2)")]
    if not tuning:
        return blocks + [_Text("The study has no tuning section.")]
    blocks.append(_Figure("tuning", "Damping ratio and damped frequency of the swept channel "
                          "over the gain grid (equivalents of thesis Figs. 3.16 and 3.17); "
                          "blank cells have no second-order fit; the star marks the chosen "
                          "gains."))
    rel = tuning.get("relationship") or {}
    laws = [rel[q] for q in ("k_eq", "c_eq", "i_eq") if q in rel]
    if laws:
        blocks.append(_Text(f"Gains-to-equivalent-system law from the {rel.get('method')} fit "
                            f"on {format_value(rel.get('points'))} grid points: "
                            "q = const + per_kp_theta kp_theta + per_kd_theta kd_theta."))
        blocks.append(_table("Relationship between the gains and the equivalent system",
                             ("quantity", "const", "per kp_theta", "per kd_theta",
                              "residual [1]", "unit"),
                             ((q["quantity"], q["const"], q["per_kp_theta"],
                               q["per_kd_theta"], q["residual"], q["units"]["const"])
                              for q in laws)))
    if tuning.get("choice"):
        blocks.append(_table("Chosen equivalent system and gains (steps 5-6)",
                             ("item", "value"), _flatten(tuning["choice"])))
    if tuning.get("gains"):
        blocks.append(_table("Tuned controller gains", ("gain", "value"),
                             _flatten(tuning["gains"])))
    for by_method in (tuning.get("tables") or {}).values():
        for method, table in by_method.items():
            axes = table_axes(table[0][0])
            blocks.append(_table(f"{table[0][0]}, {method} fit",
                                 [f"{axes['r']} \\ {axes['c']}"]
                                 + [format_value(v) for v in table[0][1:]], table[1:],
                                 collapsed=True))
    return blocks


def _comparison_blocks(results: Mapping[str, Any]) -> list[_Block]:
    blocks: list[_Block] = [_Heading(2, "Comparison of designs")]
    ocp = results.get("ocp")
    if ocp:
        blocks.append(_Text(f"Physical-limit OCP ({ocp.get('status')}): peak deviation "
                            f"{format_value(ocp.get('peak_deviation_deg'))} deg, exit error "
                            f"{format_value(ocp.get('exit_error_deg'))} deg; a design's gap is "
                            "its peak deviation over this optimum."))
    else:
        blocks.append(_Text("No physical-limit OCP result."))
    columns = comparison_columns(results)
    blocks.append(_table("Single shot, every design (" + MISSING_TEXT
                         + ": no value: failed or unstable run, not recovered, or not an MPC)",
                         (label for _, label in columns),
                         (row.values() for row in comparison_rows(results)),
                         table_id="comparison"))
    return blocks


def _time_blocks(results: Mapping[str, Any]) -> list[_Block]:
    blocks: list[_Block] = [_Heading(2, "Response through the shot")]
    drawn = trajectories(results)
    if not drawn:
        return blocks + [_Text("No design has a trajectory to plot.")]
    left = [n for n in results["designs"] if n not in drawn]
    note = (" Not drawn (no trajectory): " + ", ".join(left) + ".") if left else ""
    common = ("Dotted vertical lines: pulse start of each shot; dashed lines: unstable "
              "designs (axes scaled to the stable ones)." + note)
    return blocks + [
        _Figure("attitude", "Attitude of every design against time through the single shot"
                + (", with the physical-limit OCP's pitch dashed black. " if
                   (results.get("ocp") or {}).get("theta_deg") else ". ") + common),
        _Figure("position", "Position of every design against time. " + common),
        _Figure("commands", "Rotor commands of every design against time. " + common)]


def _jitter_blocks(results: Mapping[str, Any]) -> list[_Block]:
    blocks: list[_Block] = [_Heading(2, "Trigger jitter")]
    runs = {n: d["jitter"] for n, d in results["designs"].items() if d.get("jitter")}
    if not runs:
        return blocks + [_Text("No design has jitter runs.")]
    keys = sorted({k for r in runs.values() for k in r}, key=float)
    metrics = (("exit_error_deg", "exit error [deg]"),
               ("peak_deviation_deg", "peak deviation [deg]"))
    header = ["design"] + [f"{label}, {k} ms" for _, label in metrics for k in keys]
    rows = ([name] + [(r.get(k) or {}).get(m) for m, _ in metrics for k in keys]
            for name, r in runs.items())
    return blocks + [
        _table("Exit error and peak deviation against the trigger jitter bound", header, rows),
        _Figure("jitter", "Exit pointing error (left) and peak deviation (right) against the "
                "trigger jitter bound, one line per design with jitter runs.")]


def _burst_blocks(results: Mapping[str, Any]) -> list[_Block]:
    blocks: list[_Block] = [_Heading(2, "Burst: shot pattern, precision and accuracy")]
    with_burst = {n: d["burst"] for n, d in results["designs"].items() if d.get("burst")}
    if not with_burst:
        return blocks + [_Text("No design has a burst result.")]
    blocks.append(_table("Burst statistics per design (accuracy: mean exit direction from the "
                         "aim; precision: spread of the exit directions)",
                         ["design"] + [label for _, label in _BURST_COLUMNS],
                         ([n] + [(b.get("metrics") or {}).get(k) for k, _ in _BURST_COLUMNS]
                          for n, b in with_burst.items())))
    if burst_designs(results):
        blocks.append(_Figure("burst", "Predicted shot pattern on the target per design: "
                              "predicted hits, CEP circle about the mean point of impact (x), "
                              "and the aim point (+); accuracy offset, precision (max spread) "
                              "and CEP in each title."))
    return blocks


def _verdict_blocks(results: Mapping[str, Any]) -> list[_Block]:
    verdict = results.get("verdict") or {}
    text = verdict.get("text") or "No verdict in the results."
    best = verdict.get("best")
    return [_Heading(2, "Verdict"),
            _Text((f"Best design: {best}. " if best else "") + text, verdict=True),
            _Text(trade_offs(results))]


def _blocks(results: Mapping[str, Any]) -> list[_Block]:
    plant = (results.get("study") or {}).get("plant", MISSING_TEXT)
    sections: tuple[Callable[[Mapping[str, Any]], list[_Block]], ...] = (
        _study_blocks, _linear_blocks, _tuning_blocks, _comparison_blocks, _time_blocks,
        _jitter_blocks, _burst_blocks, _verdict_blocks)
    out: list[_Block] = [_Heading(1, f"Recoil mitigation: design comparison, {plant}")]
    for section in sections:
        out += section(results)
    return out


_BUILDERS: dict[str, Callable[[Mapping[str, Any]], Figure]] = {
    "tuning": tuning_figure, "attitude": attitude_figure, "position": position_figure,
    "commands": commands_figure, "jitter": jitter_figure, "burst": burst_figure}


def render_figures(results: Mapping[str, Any]) -> dict[str, bytes]:
    """PNG bytes of every figure the report shows, by name (``attitude``, ``position``,
    ``commands``, ``jitter``, ``burst``, ``tuning``; only those the results can fill)."""
    return {b.name: png_bytes(_BUILDERS[b.name](results))
            for b in _blocks(results) if isinstance(b, _Figure)}


# ---------------------------------------------------------------- HTML and Markdown

def _data_uri(png: bytes) -> str:
    return "data:image/png;base64," + base64.b64encode(png).decode("ascii")


_NUMBER = re.compile(r"^-?\d+(\.\d+)?(e[+-]\d+)?$")


def _td(cell: str) -> str:
    """A cell, right-aligned when it holds a number (or no value), left-aligned text else."""
    if _NUMBER.match(cell) or cell == MISSING_TEXT:
        return f"<td>{html.escape(cell)}</td>"
    return f'<td class="text">{html.escape(cell)}</td>'


def _html_table(t: _Table) -> str:
    e = html.escape
    head = "".join(f"<th>{e(h)}</th>" for h in t.header)
    body = "".join("<tr>" + "".join(_td(c) for c in r) + "</tr>" for r in t.rows)
    ident = f' id="{e(t.table_id)}"' if t.table_id else ""
    table = (f"<table{ident}><caption>{e(t.caption)}</caption><thead><tr>{head}</tr></thead>"
             f"<tbody>{body}</tbody></table>")
    return (f"<details><summary>{e(t.caption)}</summary>{table}</details>" if t.collapsed
            else table)


def _html(blocks: list[_Block], pngs: Mapping[str, bytes], title: str) -> str:
    e = html.escape
    parts = []
    for b in blocks:
        if isinstance(b, _Heading):
            parts.append(f"<h{b.level}>{e(b.text)}</h{b.level}>")
        elif isinstance(b, _Text):
            parts.append(f'<p class="verdict">{e(b.text)}</p>' if b.verdict
                         else f"<p>{e(b.text)}</p>")
        elif isinstance(b, _Table):
            parts.append(_html_table(b))
        else:
            parts.append(f'<figure id="fig-{e(b.name)}"><img src="{_data_uri(pngs[b.name])}" '
                         f'alt="{e(b.caption)}"><figcaption>{e(b.caption)}</figcaption></figure>')
    return ("<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n"
            f"<title>{e(title)}</title>\n<style>{_CSS}</style>\n</head>\n<body>\n"
            + "\n".join(parts) + "\n</body>\n</html>\n")


_MD_SPECIAL = re.compile(r"([\\`*_|<>])")


def md_escape(text: str) -> str:
    """Text as literal Markdown: special characters backslash-escaped, one line."""
    return _MD_SPECIAL.sub(r"\\\1", " ".join(str(text).split()))


def _md_table(t: _Table) -> str:
    def line(cells: Iterable[str]) -> str:
        return "| " + " | ".join(md_escape(c) for c in cells) + " |"

    return "\n".join([f"**{md_escape(t.caption)}**", "", line(t.header),
                      "|" + "|".join("---" for _ in t.header) + "|"]
                     + [line(r) for r in t.rows])


def _markdown(blocks: list[_Block], image: Callable[[str], str]) -> str:
    parts = []
    for b in blocks:
        if isinstance(b, _Heading):
            parts.append("#" * b.level + " " + md_escape(b.text))
        elif isinstance(b, _Text):
            parts.append(("> " if b.verdict else "") + md_escape(b.text))
        elif isinstance(b, _Table):
            parts.append(_md_table(b))
        else:
            parts.append(f"![{md_escape(b.caption)}]({image(b.name)})\n\n"
                         f"*{md_escape(b.caption)}*")
    return "\n\n".join(parts) + "\n"


def _title(results: Mapping[str, Any]) -> str:
    return f"recoilctl report: {(results.get('study') or {}).get('source', MISSING_TEXT)}"


def render_html(results: Mapping[str, Any], *,
                figures: Mapping[str, bytes] | None = None) -> str:
    """The report as one self-contained HTML page (inline CSS, figures as ``data:`` URIs).

    Parameters
    ----------
    results : Mapping
        The ``results.json`` dictionary.
    figures : Mapping[str, bytes], optional
        Already rendered PNGs (:func:`render_figures`) to reuse; default render them.
    """
    blocks = _blocks(results)
    pngs = render_figures(results) if figures is None else figures
    return _html(blocks, pngs, _title(results))


def render_markdown(results: Mapping[str, Any], *, figure_dir: str | None = None,
                    figures: Mapping[str, bytes] | None = None) -> str:
    """The report as Markdown with the same tables, numbers and captions as the HTML.

    Parameters
    ----------
    results : Mapping
        The ``results.json`` dictionary.
    figure_dir : str, optional
        Relative folder of the figure files: images link ``<figure_dir>/<name>.png`` (the
        caller writes :func:`render_figures`'s PNGs there). Default: embed ``data:`` URIs.
    figures : Mapping[str, bytes], optional
        Already rendered PNGs to reuse when embedding.
    """
    blocks = _blocks(results)
    if figure_dir is not None:
        return _markdown(blocks, lambda name: f"{figure_dir}/{name}.png")
    pngs = render_figures(results) if figures is None else figures
    return _markdown(blocks, lambda name: _data_uri(pngs[name]))


def write_report(results: Mapping[str, Any], directory: str | os.PathLike[str]
                 ) -> dict[str, Path]:
    """Write ``report.html``, ``report.md`` and the Markdown's ``figures/<name>.png``.

    Each file is written atomically (temporary file and :func:`os.replace`); the figures are
    rendered once for both reports.

    Returns
    -------
    dict of str to Path
        Every file written, keyed by its path relative to ``directory``
        (``"report.html"``, ``"report.md"``, ``"figures/attitude.png"``, ...).
    """
    root = Path(directory)
    pngs = render_figures(results)
    written = {}
    for name, png in pngs.items():
        rel = f"{FIGURE_DIR}/{name}.png"
        write_atomic(root / rel, png)
        written[rel] = root / rel
    pages = {"report.html": render_html(results, figures=pngs),
             "report.md": render_markdown(results, figure_dir=FIGURE_DIR)}
    for rel, text in pages.items():
        write_atomic(root / rel, text)
        written[rel] = root / rel
    return written
