"""The report's account of its inputs: the study as resolved, the software versions, and the
linear analysis about the trim (poles, transfer functions, second-order fits)."""

from __future__ import annotations

import json
from typing import Any, Mapping

from recoilctl.report.blocks import TABLE_DIR, Block, CsvFile, Heading, Paragraph, table
from recoilctl.report.format import MISSING, flatten, polynomial


def _raw(value: Any) -> Any:
    """A setting as a CSV value: a scalar as it is, a list or an empty mapping as JSON."""
    return json.dumps(value) if isinstance(value, (list, Mapping)) else value


def study_csv(study: Mapping[str, Any]) -> CsvFile:
    """The study as resolved, one setting a row, as its CSV file."""
    return CsvFile(f"{TABLE_DIR}/study.csv",
                   "Every setting of the study as resolved: dotted path and value (lists as "
                   "JSON).", (("setting", "value"), *flatten(study, leaf=_raw)))


def study_blocks(results: Mapping[str, Any]) -> list[Block]:
    """What was run: source, plant, designs with their status, settings and versions."""
    study = results.get("study") or {}
    listing = ", ".join(f"{name} ({d.get('kind')}, {d.get('status')})"
                        for name, d in results["designs"].items())
    blocks: list[Block] = [
        Heading(2, "Study summary"),
        Paragraph(f"Study {study.get('source', MISSING)}, plant {study.get('plant', MISSING)}. "
                  f"Designs compared: {listing}."),
        table("Study as resolved", ("setting", "value"), flatten(study), collapsed=True,
              csv=study_csv(study))]
    if results.get("versions"):
        blocks.append(table("Software versions", ("package", "version"),
                            flatten(results["versions"])))
    return blocks


def _channel(tf: Mapping[str, Any]) -> str:
    return f"{tf['input']} \u2192 {tf['output']}"


def _fit(tf: Mapping[str, Any], kind: str, keys: tuple[str, ...]) -> list[Any]:
    return [(tf.get(kind) or {}).get(k) for k in keys]


def linear_blocks(results: Mapping[str, Any]) -> list[Block]:
    """Poles, transfer functions (minimal and full) and Eq. (3.10) fits of the linear model."""
    linear = results.get("linear")
    blocks: list[Block] = [Heading(2, "Linear analysis")]
    if not linear:
        return blocks + [Paragraph("The results hold no linear analysis.")]
    if linear.get("states"):
        blocks.append(Paragraph("Linearised about the trim; states: "
                                + ", ".join(linear["states"]) + "."))
    blocks.append(table("Poles of the linear model",
                        ("real part [1/s]", "imaginary part [rad/s]"), linear.get("poles", ())))
    tfs = linear.get("transfer_functions", ())
    live = [tf for tf in tfs if any(c != 0 for c in tf["full"]["num"])]
    zero = [_channel(tf) for tf in tfs if tf not in live]
    blocks.append(table("Transfer functions, minimal form (numerator / denominator in s)",
                        ("channel", "numerator", "denominator"),
                        ((_channel(tf), polynomial(tf["minimal"]["num"]),
                          polynomial(tf["minimal"]["den"])) for tf in live)))
    blocks.append(table("Transfer functions, full form (before cancellation)",
                        ("channel", "numerator", "denominator"),
                        ((_channel(tf), polynomial(tf["full"]["num"]),
                          polynomial(tf["full"]["den"])) for tf in live), collapsed=True))
    if zero:
        blocks.append(Paragraph("Identically zero channels: " + ", ".join(zero) + "."))
    blocks.append(table(
        "Second-order fits, Eq. (3.10), against the exact dominant pole pair",
        ("channel", "fit gain K", "fit wn [rad/s]", "fit zeta [1]", "fit wd [rad/s]",
         "fit error [1]", "dominant gain K", "dominant wn [rad/s]", "dominant zeta [1]",
         "dominant wd [rad/s]", "note"),
        ([_channel(tf)] + _fit(tf, "second_order", ("gain", "wn", "zeta", "wd", "fit_error"))
         + _fit(tf, "dominant", ("gain", "wn", "zeta", "wd"))
         + [tf.get("second_order_note")] for tf in live)))
    return blocks
