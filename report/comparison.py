"""The comparison of designs as data: one row of single-shot metrics and run statistics per
design, and the trade-off sentence that names the best design in each headline metric.

Nothing is recomputed: every number is the results' own, so the table equals ``metrics.json``.
"""

from __future__ import annotations

from typing import Any, Mapping

from recoilctl.report.format import format_value
from recoilctl.report.status import parse_status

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


def single_metrics(design: Mapping[str, Any]) -> dict[str, Any]:
    """A design's single-shot metrics (empty when it has none)."""
    return dict(((design.get("single") or {}).get("metrics")) or {})


def _effort_keys(results: Mapping[str, Any]) -> list[str]:
    keys: dict[str, None] = {}
    for design in results["designs"].values():
        keys.update({k: None for k in single_metrics(design) if k.startswith(_EFFORT_PREFIX)})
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
    (else the metrics' ``controller``), ``ocp_gap`` from the design. A design that did not get
    through its single shot is a row of its kind, status and error with every number None; one
    whose later scenario failed (``failed: burst``) keeps its single-shot numbers.
    """
    columns = [key for key, _ in comparison_columns(results)]
    stat_keys = dict(_STAT_COLUMNS)
    rows = []
    for name, design in results["designs"].items():
        metrics = single_metrics(design)
        stats = design.get("controller_stats")
        stats = (metrics.get("controller") if stats is None else stats) or {}
        source = {"design": name, "kind": design.get("kind"), "status": design.get("status"),
                  "error": design.get("error"), "ocp_gap": design.get("ocp_gap")}
        row = {}
        for key in columns:
            if key in source:
                row[key] = source[key]
            elif key in stat_keys:
                row[key] = stats.get(key)
            else:
                row[key] = metrics.get(key)
        rows.append(row)
    return rows


def trade_offs(results: Mapping[str, Any]) -> str:
    """One sentence naming, among the designs with status ``ok`` (those the verdict weighs),
    the best in each of :data:`TRADE_OFFS` with its value as the table shows it."""
    rows = [r for r in comparison_rows(results) if parse_status(r["status"]).ok]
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
