"""The main job's validation stage: every design through the same scenarios, one results value.

Each design is built, checked for closed-loop stability, and simulated on the nonlinear model
through a single shot (at several trigger delays) and a burst. A design that fails to build,
is unstable or fails in simulation is recorded with its reason and does not stop the others.
"""

from __future__ import annotations

import dataclasses
import traceback
from dataclasses import dataclass
from typing import Any, Callable, Mapping

import numpy as np

from recoilctl.design.controller import Controller
from recoilctl.design.stability import require_stable
from recoilctl.linearize.linear_model import linearize
from recoilctl.ocp.model import PlantModel
from recoilctl.ocp.trim import OperatingPoint
from recoilctl.validate.evaluate import Evaluation, Judging, evaluate
from recoilctl.validate.scenario import Scenario

JITTERS_MS = (0.0, 1.0, 2.0, 5.0)
TRAJECTORY_POINTS = 600
"""Samples kept per trajectory in the results (the full trajectory goes to CSV)."""
PATTERN_POINTS = 2000
"""Predicted hits kept per burst pattern in the results (of the Monte-Carlo draw)."""

DesignFactory = Callable[[tuple[float, ...], float], Controller]
"""Builds a design for a scenario's commanded shot times [s] and trigger jitter [s]: designs
that anticipate the shot (a preview MPC) are told what a flight controller would know."""


@dataclass(frozen=True)
class RunScenarios:
    """The scenarios every design is judged on.

    Parameters
    ----------
    single : Scenario
        One shot (the first of the study's shots), no trigger delay.
    burst : Scenario
        The burst, with the study's trigger jitter.
    jitters_ms : tuple of float
        Trigger delays [ms] at which the single shot is repeated (uniform draws up to the
        value; 0 = on time).
    """

    single: Scenario
    burst: Scenario
    jitters_ms: tuple[float, ...] = JITTERS_MS


def _decimate(traj_dict: dict[str, Any], n: int) -> dict[str, Any]:
    t = traj_dict["t"]
    step = max(1, len(t) // n)
    keep = slice(None, None, step)
    return {"t": t[keep],
            "states": {k: v[keep] for k, v in traj_dict["states"].items()},
            "controls": {k: v[keep] for k, v in traj_dict["controls"].items()},
            "shots": traj_dict["shots"], "units": traj_dict["units"]}


def _headline(ev: Evaluation) -> dict[str, Any]:
    metrics = ev.metrics()
    return {k: v for k, v in metrics.items() if k not in ("per_shot", "summary", "burst")}


def _has_law(controller: Controller) -> bool:
    return hasattr(controller, "law")


def evaluate_design(model: PlantModel, op: OperatingPoint, factory: DesignFactory,
                    scenarios: RunScenarios, judging: Judging, *,
                    launcher_direction: tuple[float, float, float] | None = None
                    ) -> tuple[dict[str, Any], Evaluation | None]:
    """Build one design and judge it on every scenario.

    Returns
    -------
    entry : dict
        The design's results entry (``kind``, ``status``, ``error``, ``gain_table``, ``single``,
        ``jitter``, ``burst``, ``controller_stats``).
    single : Evaluation or None
        The single-shot evaluation (for the CSV trajectory), ``None`` on failure.
    """
    entry: dict[str, Any] = {"kind": None, "status": "failed", "error": None}

    def build(scenario: Scenario) -> Controller:
        return factory(tuple(scenario.shots), scenario.trigger_jitter)

    try:
        controller = build(scenarios.single)
        entry.update(kind=controller.kind, rate_hz=controller.rate_hz,
                     gain_table=controller.gain_table().as_dict())
        if _has_law(controller):
            require_stable(linearize(model, op, controller=controller))
        kw = dict(trim_u=op.u, judging=judging, launcher_direction=launcher_direction)
        single = evaluate(model, controller, scenarios.single, **kw)
        entry["single"] = {"metrics": _headline(single),
                           "trajectory": _decimate(single.trajectory.as_dict(),
                                                   TRAJECTORY_POINTS)}
        entry["controller_stats"] = single.controller_stats
        entry["jitter"] = {}
        for ms in scenarios.jitters_ms:
            jittered = dataclasses.replace(scenarios.single, trigger_jitter=ms * 1e-3)
            m = evaluate(model, build(jittered), jittered, **kw).metrics()
            entry["jitter"][f"{ms:g}"] = {k: m[k] for k in ("exit_error_deg",
                                                            "peak_deviation_deg",
                                                            "recovery_time_s", "status")}
        burst = evaluate(model, build(scenarios.burst), scenarios.burst, **kw)
        entry["burst"] = {
            "metrics": burst.burst.as_dict() if burst.burst is not None else None,
            "summary": burst.summary,
            "points": (burst.burst.points[:PATTERN_POINTS].tolist()
                       if burst.burst is not None and burst.burst.points is not None else []),
            "exit": [[m.exit_elevation_deg, m.exit_azimuth_deg] for m in burst.shots]}
        status = single.summary["status"]
        entry["status"] = "unstable" if status == "unstable" else "ok"
        return entry, single
    except Exception as err:  # noqa: BLE001 -- one design's failure must not hide the others
        entry["status"] = "unstable" if type(err).__name__ == "UnstableError" else "failed"
        entry["error"] = f"{type(err).__name__}: {err}"
        entry["traceback"] = traceback.format_exc(limit=3)
        return entry, None


def verdict(designs: Mapping[str, dict[str, Any]]) -> dict[str, Any]:
    """The best design for aim: smallest peak deviation around the shot among those that held.

    Ties on peak deviation (within 1 %) go to the faster recovery.
    """
    ok = {n: d["single"]["metrics"] for n, d in designs.items()
          if d["status"] == "ok" and d["single"]["metrics"].get("peak_deviation_deg") is not None}
    if not ok:
        return {"best": None, "text": "No design held the vehicle through the shot."}

    def key(name: str) -> tuple[float, float]:
        m = ok[name]
        rec = m.get("recovery_time_s")
        return (round(m["peak_deviation_deg"], 2), rec if rec is not None else np.inf)

    best = min(ok, key=key)
    m = ok[best]
    rec = m.get("recovery_time_s")
    rec_text = f"recovers within tolerance after {rec:.2f} s" if rec is not None else \
        "does not settle back onto the aim within the run"
    text = (f"{best} keeps the attitude closest to the aim around the shot "
            f"({m['peak_deviation_deg']:.2f} deg peak deviation, "
            f"{m['exit_error_deg']:.3f} deg at projectile exit) and {rec_text}; its peak "
            f"position excursion is {m['peak_position_excursion_m']:.3f} m.")
    return {"best": best, "text": text}


def validate_designs(model: PlantModel, op: OperatingPoint,
                     designs: Mapping[str, DesignFactory], scenarios: RunScenarios,
                     judging: Judging, *, launcher_direction=None,
                     progress: Callable[[str], None] | None = None
                     ) -> tuple[dict[str, dict[str, Any]], dict[str, Evaluation]]:
    """Judge every design; returns the results entries and the single-shot evaluations."""
    entries, singles = {}, {}
    for name, factory in designs.items():
        if progress:
            progress(name)
        entry, single = evaluate_design(model, op, factory, scenarios, judging,
                                        launcher_direction=launcher_direction)
        entries[name] = entry
        if single is not None:
            singles[name] = single
    return entries, singles
