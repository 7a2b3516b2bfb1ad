"""The report's section on the recoil feed-forward a stock autopilot can fly: how much of the
preview MPC's benefit ``cascade-ff`` keeps, against the plain cascade it is played on.

The MPC it is held against is the one whose profile it plays: its gain table's
``feedforward_source`` names the kind and the hold (the aim-hold MPC, ``hold = "aim"``), which
the main job runs as ``mpc-aim`` (:data:`HOLD_DESIGNS`). The share of the benefit kept is

.. math:: \\frac{p_{cascade} - p_{cascade\\text{-}ff}}{p_{cascade} - p_{mpc\\text{-}aim}}

of the peak deviations :math:`p` around the shot (1: all of it, 0: none), per scenario: the
nominal single shot and each trigger delay (a run's campaign is the robustness section's).
"""

from __future__ import annotations

from typing import Any, Mapping

from recoilctl.report.blocks import Block, Heading, Paragraph, table

HOLD_DESIGNS = {("mpc", "station"): "mpc", ("mpc", "aim"): "mpc-aim"}
"""The main job's design of each (kind, hold) a feed-forward profile can come from
(:func:`recoilctl.design.mpc.mpc_kind.candidates`)."""
PLAYED_DEFAULT = ("mpc", "aim")
"""What ``cascade-ff`` plays when its gain table does not say: the aim-hold MPC's profile."""


def played_mpc(results: Mapping[str, Any], name: str) -> str:
    """The design whose profile the feed-forward design ``name`` plays (``mpc-aim``), read off
    its gain table's ``feedforward_source``; it need not be in the run."""
    extra = ((results["designs"][name].get("gain_table") or {}).get("extra") or {})
    source = extra.get("feedforward_source") or {}
    key = (source.get("reference", PLAYED_DEFAULT[0]), source.get("hold", PLAYED_DEFAULT[1]))
    return HOLD_DESIGNS.get(key, "-".join(key))


def _baseline(results: Mapping[str, Any], name: str) -> str | None:
    extra = ((results["designs"][name].get("gain_table") or {}).get("extra") or {})
    base = (extra.get("mapping") or {}).get("baseline")
    return base if base in results["designs"] else (
        "cascade" if "cascade" in results["designs"] else None)


def _peak(design: Mapping[str, Any], scenario: str) -> tuple[float | None, float | None]:
    if scenario == "nominal":
        head = (design.get("single") or {}).get("metrics") or {}
    else:
        head = (design.get("jitter") or {}).get(scenario) or {}
    return head.get("peak_deviation_deg"), head.get("exit_error_deg")


def _kept(cascade: float | None, ff: float | None, mpc: float | None) -> float | None:
    if None in (cascade, ff, mpc) or cascade == mpc:
        return None
    return (cascade - ff) / (cascade - mpc)


def feedforward_blocks(results: Mapping[str, Any]) -> list[Block]:
    """The section (empty when the run has no ``cascade-ff`` design)."""
    designs = results.get("designs") or {}
    ff_names = [n for n, d in designs.items() if d.get("kind") == "cascade-ff"]
    if not ff_names:
        return []
    blocks: list[Block] = [Heading(2, "Recoil feed-forward on the autopilot's cascade")]
    for name in ff_names:
        base, mpc = _baseline(results, name), played_mpc(results, name)
        if base is None or mpc not in designs:
            blocks.append(Paragraph(f"{name}: no {'plain cascade' if base is None else mpc} "
                                    "in this run to compare with."))
            continue
        scenarios = ["nominal"] + [k for k in (designs[name].get("jitter") or {})
                                   if k != "0"]
        rows = []
        for scenario in scenarios:
            p_base, _ = _peak(designs[base], scenario)
            p_ff, e_ff = _peak(designs[name], scenario)
            p_mpc, e_mpc = _peak(designs[mpc], scenario)
            rows.append(("nominal" if scenario == "nominal" else f"trigger delay up to "
                         f"{scenario} ms", p_base, p_ff, p_mpc, _kept(p_base, p_ff, p_mpc),
                         None if None in (p_ff, p_mpc) or not p_mpc else p_ff / p_mpc,
                         e_ff, e_mpc))
        blocks.append(Paragraph(
            f"{name} plays the nominal shot manoeuvre of {mpc}, the preview MPC whose profile "
            "it carries, as a normalised torque and "
            f"thrust profile on {base} (autopilot/{name}.*.ff.csv and .ff.h are the profile, "
            f"autopilot/{name}.*.param[s] the gains). Benefit kept: (peak of {base} - peak of "
            f"{name}) / (peak of {base} - peak of {mpc})."))
        blocks.append(table(
            f"{name}: peak deviation around the shot [deg]",
            ("scenario", base, name, mpc, "MPC benefit kept", f"{name} / {mpc}",
             f"{name} exit error [deg]", f"{mpc} exit error [deg]"), rows,
            table_id=f"feedforward-{name}"))
    return blocks
