"""The report's robustness section (``run --campaign N``): every design flown in worlds drawn
from the study's spreads, the probability of meeting the tolerances, the distributions of the
headline metrics, the ten worst samples with their draws, and the robust verdict beside the
nominal one."""

from __future__ import annotations

from typing import Any, Mapping

from recoilctl.report.blocks import Block, CsvFile, Figure, Heading, Paragraph, table
from recoilctl.report.format import MISSING

TABLE_DIR = "tables"
COLUMNS = (("exit_error_deg", "exit error [deg]"), ("peak_deviation_deg", "peak deviation [deg]"),
           ("peak_position_excursion_m", "position excursion [m]"),
           ("recovery_time_s", "recovery [s]"))
"""The summarised metrics (``metrics.json`` names) and their column labels."""


def _quantile(summary: Mapping[str, Any], metric: str, key: str) -> Any:
    stats = (summary.get("summary") or {}).get(metric)
    return stats.get(key) if stats else None


def _worst_csv(name: str, worst: list[Mapping[str, Any]]) -> CsvFile:
    keys = sorted({k for w in worst for k in w["draw"]})
    rows = [("sample", *keys, *(m for m, _ in COLUMNS), "status")]
    rows += [(w["sample"], *(w["draw"].get(k) for k in keys),
              *(w["metrics"].get(m) for m, _ in COLUMNS), w["metrics"].get("status"))
             for w in worst]
    return CsvFile(f"{TABLE_DIR}/worst_{name}.csv",
                   f"{name}: the samples with the largest peak deviation and their draws",
                   tuple(rows))


def robustness_blocks(results: Mapping[str, Any]) -> list[Block]:
    """The section (empty when the run flew no campaign)."""
    robust = results.get("robustness")
    if not robust:
        return []
    samples, designs = robust["samples"], robust["designs"]
    nominal = (results.get("verdict") or {}).get("best")
    flown = robust.get("scenario") or "the study's scenario"
    blocks: list[Block] = [
        Heading(2, f"Robustness: {samples} sampled worlds per design"),
        Paragraph(f"Robust verdict: {robust['verdict']['text']} (Nominal verdict: "
                  f"{nominal or MISSING}, on the main job's burst.)", verdict=True),
        Paragraph("Every design is built on the nominal study, each shot planned against the "
                  "trigger latency's spread (not its drawn value); each sample draws the true "
                  "plant, launcher, trigger timing and sensor noise "
                  f"(seed {robust['seed']}) and flies {flown}; the controllers see the angles "
                  "through the flight controller's attitude estimator. A sample meets the "
                  "tolerances when it meets the study's requirements as the nominal verdict "
                  "judges a burst: the design held, the exit error within the tolerance, the "
                  "vehicle within the station distance and the tilt bound over the flight, "
                  "and the attitude settled onto the aim after the last shot. Every figure is "
                  "over the samples drawn: one that could not be flown is a miss, and a "
                  "sample without a value (not flown, not recovered) ranks above every value, "
                  "so that a "
                  f"quantile that reaches one is {MISSING}. Campaign wall time "
                  f"{robust['seconds']:.1f} s."),
        table("What each sample draws (study key: distribution)", ("key", "distribution"),
              sorted(robust["distributions"].items())),
    ]
    header = ["design", "P(meets tolerances)", "P(exit within tol)", "failed"]
    for _, label in COLUMNS:
        header += [f"{label} p50", f"{label} p95"]
    rows = []
    for name, s in designs.items():
        row: list[Any] = [name, s.get("p_meets_tolerances"), s.get("p_exit_within_tol"),
                          s.get("failed")]
        for metric, _ in COLUMNS:
            row += [_quantile(s, metric, "p50"), _quantile(s, metric, "p95")]
        rows.append(row)
    blocks.append(table(f"Campaign, every design ({samples} samples of {flown})", header,
                        rows, table_id="robustness"))
    if robust.get("values"):
        blocks.append(Figure("robustness", f"Cumulative distributions over the sampled "
                             f"worlds of {flown}, one line per design"))
    skipped = robust.get("skipped") or {}
    if skipped:
        blocks.append(Paragraph("Not flown in the campaign: " + "; ".join(
            f"{n} ({why})" for n, why in skipped.items()) + "."))
    if robust.get("failures"):
        blocks.append(Paragraph(f"{len(robust['failures'])} samples could not be flown (their "
                                "draws and errors are in results.json, robustness.failures)."))
    for name, worst in (robust.get("worst") or {}).items():
        if not worst:
            continue
        csv = _worst_csv(name, worst)
        blocks.append(table(f"{name}: the {len(worst)} worst samples by peak deviation",
                            csv.rows[0], csv.rows[1:], collapsed=True, csv=csv))
    return blocks
