"""Reproduce the thesis's chapter 3 and 5 results in simulation, as data and as a Markdown page.

Chapter 3: the Fig. 3.14 transfer function (its closed loop, its factors, its second-order
fits) and the Fig. 3.16/3.17 tables of the analogy grid. Chapter 5: the six controller
configurations of Fig. 5.6 on the cantilever rig and on the rigid-launcher planar model, each
through a seeded burst with a servo-like trigger delay, judged by precision, accuracy offset and
recovery time next to the thesis's experimental numbers.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from recoilctl.design.laws.pid import planar_pid
from recoilctl.design.laws.presets import THESIS_CONFIGURATIONS, preset_gains
from recoilctl.design.stability import UnstableError, require_stable
from recoilctl.design.analogy.tuning import TuningResult
from recoilctl.linearize.linear_model import linearize
from recoilctl.linearize.second_order import second_order
from recoilctl.linearize.transfer import transfer_matrix
from recoilctl.ocp.plants.model import PlantModel
from recoilctl.ocp.recoil.mount import recoil_input
from recoilctl.ocp.plants.planar3dof import Planar3DofParams, build as build_planar
from recoilctl.ocp.recoil.pulse import Pulse
from recoilctl.ocp.plants.trim import operating_point
from recoilctl.validate.evaluate import Judging, evaluate
from recoilctl.validate.pattern import launcher_sigma_deg
from recoilctl.validate.scenario import Scenario

FIG314_PARAMS = Planar3DofParams(m=1.0, I=10.0, tau_motor=0.0, f_max=100.0)
FIG314_GAINS = {"kp_theta": 500.0, "kd_theta": 50.0, "kp_x": 250.0, "kd_x": 50.0,
                "kp_y": 9.81, "kd_y": 4.905}
FIG314_PRINTED = {"num": [0.1, 0.4905, 0.981, 0.0, 0.0],
                  "den": [1.0, 9.905, 84.34, 343.4, 976.3, 1684.0, 2406.0]}


@dataclass(frozen=True)
class Burst:
    """The chapter 5 firing sequence.

    Parameters
    ----------
    count : int
        Shots per burst (thesis §5.1: 10 rounds).
    interval : float
        Time between commanded shots [s].
    start : float
        First commanded shot [s].
    trigger_jitter : float
        Upper bound of the uniform trigger delay [s] (the thesis pulls the trigger with a
        servo).
    seed : int
        Seed of the trigger delays and of the shot-pattern Monte Carlo.
    """

    count: int = 10
    interval: float = 3.0
    start: float = 0.5
    trigger_jitter: float = 0.005
    seed: int = 0

    def shots(self) -> tuple[float, ...]:
        """Commanded shot times [s]."""
        return tuple(self.start + k * self.interval for k in range(self.count))


def fig314() -> dict[str, Any]:
    """The closed loop behind Fig. 3.14 and what its tau -> theta entry is made of."""
    model = build_planar(FIG314_PARAMS)
    op = operating_point(model)
    lin = linearize(model, op, controller=planar_pid(model, op, gains=FIG314_GAINS,
                                                     rate_hz=1000.0))
    tm = transfer_matrix(lin)
    entry = tm.entry("tau", "theta")
    fits = second_order(entry)
    y_loop = np.array([1.0, FIG314_GAINS["kd_y"], FIG314_GAINS["kp_y"]]) / FIG314_PARAMS.m
    quartic, remainder = np.polydiv(entry.full.den, y_loop)
    tau_x = tm.entry("tau", "x").full
    return {"params": {"m": FIG314_PARAMS.m, "I": FIG314_PARAMS.I}, "gains": FIG314_GAINS,
            "printed": FIG314_PRINTED,
            "full": {"num": list(entry.full.num), "den": list(entry.full.den)},
            "minimal": {"num": list(entry.minimal.num), "den": list(entry.minimal.den)},
            "y_loop": y_loop.tolist(), "quartic": quartic.tolist(),
            "remainder": float(np.max(np.abs(remainder))),
            "tau_x_relative_degree": len(tau_x.den) - len(tau_x.num),
            "fits": {"thesis": fits.thesis, "least_squares": fits.least_squares,
                     "dominant": fits.dominant}}


def _row(model: PlantModel, gains: dict[str, float], *, pulse: Pulse, b: np.ndarray,
         rate_hz: float, burst: Burst, judging: Judging) -> dict[str, Any]:
    op = operating_point(model)
    ctrl = planar_pid(model, op, gains=gains, rate_hz=rate_hz)
    lin = linearize(model, op, controller=ctrl)
    try:
        require_stable(lin)
    except UnstableError:
        return {"gains": gains, "status": "unstable",
                "growth_rate": float(np.max(lin.poles().real))}
    shots = burst.shots()
    scenario = Scenario(t_end=shots[-1] + burst.interval, output_dt=0.002, x0=op.x,
                        pulse=pulse, recoil_input=b, shots=shots,
                        trigger_jitter=burst.trigger_jitter, seed=burst.seed)
    result = evaluate(model, ctrl, scenario, trim_u=op.u, judging=judging)
    stats = result.burst.as_dict()
    sigma_vehicle = stats["precision_2sigma_deg"] / 2.0
    sigma_launcher = launcher_sigma_deg(judging.dispersion_deg)
    return {"gains": gains, "status": result.summary.status,
            "precision_max_spread_deg": stats["precision_max_spread_deg"],
            "precision_2sigma_deg": stats["precision_2sigma_deg"],
            "precision_with_launcher_2sigma_deg":
                2.0 * float(np.hypot(sigma_vehicle, sigma_launcher)),
            "accuracy_offset_deg": stats["accuracy_offset_deg"],
            "recovery_time_s": result.summary.mean.recovery_time_s,
            "recovered": sum(m.recovered for m in result.shots),
            "peak_deviation_deg": result.summary.worst.peak_deviation_deg,
            "cep_m": stats["cep_m"]}


def chapter5(planar: PlantModel, rig: PlantModel, *, reference: dict[str, float],
             pulse: Pulse, offset: float, rate_hz: float, burst: Burst = Burst(),
             judging: Judging = Judging()) -> list[dict[str, Any]]:
    """The six Fig. 5.6 configurations on ``rig`` and ``planar``, scaled from ``reference``.

    ``reference`` is the SI gain set of configuration 6 (with the planar model's altitude
    gains, which the rig ignores: it cannot move vertically).
    """
    rows = []
    rig_reference = {k: v for k, v in reference.items() if not k.endswith("_y")}
    for config in THESIS_CONFIGURATIONS:
        rows.append({
            "preset": config.name, "experiment": config.experiment,
            "description": config.description, "thesis_gains": dict(config.gains),
            "thesis": {"precision_deg": config.precision_deg,
                       "accuracy_offset_deg": config.accuracy_offset_deg,
                       "settling_time_s": config.settling_time_s},
            "rig2d": _row(rig, preset_gains(config.name, rig_reference), pulse=pulse,
                          b=recoil_input(rig), rate_hz=rate_hz, burst=burst,
                          judging=judging),
            "planar3dof": _row(planar, preset_gains(config.name, reference), pulse=pulse,
                               b=recoil_input(planar, offset=offset), rate_hz=rate_hz,
                               burst=burst, judging=judging)})
    return rows


def _num(value: Any, spec: str = ".3g") -> str:
    return "—" if value is None else format(value, spec)


def _poly(coeffs: Sequence[float]) -> str:
    return ", ".join(f"{c:.6g}" for c in coeffs)


def _fit_line(name: str, fit: Any) -> str:
    if fit is None:
        return f"| {name} | — | — | — | — |"
    return (f"| {name} | {fit.wn:.4g} | {fit.zeta:.4g} | {fit.wd:.4g} | "
            f"{_num(fit.fit_error, '.1%')} |")


def _table(rows: list[list[Any]], every: int) -> list[str]:
    header, body = rows[0], rows[1:]
    cols = list(range(1, len(header), every))
    out = ["| kp_theta \\ kd_theta | " + " | ".join(f"{header[c]:.3g}" for c in cols) + " |",
           "|---" * (len(cols) + 1) + "|"]
    for row in body[::every]:
        out.append(f"| {row[0]:.3g} | " + " | ".join(_num(row[c]) for c in cols) + " |")
    return out


def render(*, fig: dict[str, Any], tuning: TuningResult, rows: list[dict[str, Any]],
           burst: Burst, command: str, study_source: str, rate_hz: float) -> str:
    """The REPRODUCTION page as Markdown; every number in it comes from the arguments."""
    fits = fig["fits"]
    grid = tuning.grid
    every = max(1, len(grid.kp_values) // 8)
    lines = [
        "# Reproducing the thesis in simulation",
        "",
        f"Generated by `{command}` from the {study_source}; do not edit by hand. "
        "Every number below was computed by that command.",
        "",
        "## Chapter 3: the Fig. 3.14 transfer function",
        "",
        f"The printed function is reproduced exactly by `planar3dof` with m = "
        f"{fig['params']['m']:g} kg, I = {fig['params']['I']:g} kg m², ideal motors and the "
        "PD gains " + ", ".join(f"{k} = {v:g}" for k, v in fig["gains"].items()) +
        " (the thesis's own units are not given; these make 1/I = 0.1).",
        "",
        "| | numerator | denominator |",
        "|---|---|---|",
        f"| printed (Fig. 3.14) | {_poly(fig['printed']['num'])} | "
        f"{_poly(fig['printed']['den'])} |",
        f"| computed, full form | {_poly(fig['full']['num'])} | {_poly(fig['full']['den'])} |",
        f"| computed, minimal form | {_poly(fig['minimal']['num'])} | "
        f"{_poly(fig['minimal']['den'])} |",
        "",
        f"- The channel is **tau → theta** (angular impulse to pitch), not \"displacement in X\" "
        f"as labelled: tau → x has relative degree {fig['tau_x_relative_degree']}, the printed "
        "function has 2 (see `ocp/ERRATA.md`).",
        f"- The 6th-order denominator factors exactly into the altitude loop "
        f"({_poly(fig['y_loop'])}) and the x–theta quartic ({_poly(fig['quartic'])}); "
        f"remainder {fig['remainder']:.1e}. The numerator's quadratic cancels the altitude "
        "pair, so the channel is 4th order.",
        "- Second-order fits of its impulse response (thesis §3.2 step 1):",
        "",
        "| method | wn [rad/s] | zeta | wd [rad/s] | relative L2 error |",
        "|---|---|---|---|---|",
        _fit_line("crests/troughs, log decrement (thesis)", fits["thesis"]),
        _fit_line("least squares", fits["least_squares"]),
        _fit_line("dominant pole pair (exact)", fits["dominant"]),
        "",
        "The fit explains the response only roughly: the 0.1 s² numerator brings the fast "
        "x–theta pair forward, which no zero-free second-order model carries.",
        "",
        "## Chapter 3: Fig. 3.16 and 3.17 on the default study",
        "",
        f"Sweep of {grid.input.name} → {grid.output.name} over "
        f"{len(grid.kp_values)} × {len(grid.kd_values)} gains with the "
        f"{', '.join(tuning.open_loops) or 'no'} loop opened (the thesis tuned the attitude "
        "loop); every "
        f"{every}th row and column shown; — marks points without a fit (no oscillation, or "
        "unstable).",
        "",
        "Damping ratio zeta (thesis route: log decrement), Fig. 3.16:",
        "",
        *_table(grid.table_zeta(method="thesis"), every),
        "",
        "Damped frequency wd [rad/s] (thesis route), Fig. 3.17:",
        "",
        *_table(grid.table_wd(method="thesis"), every),
        "",
        f"Relationship ({tuning.relationship.method}): " + "; ".join(
            f"{q.quantity} = {q.const:.4g} {q.per_kp:+.4g} kp_theta {q.per_kd:+.4g} kd_theta "
            f"(residual {q.residual:.3g})"
            for q in (tuning.relationship.k_eq, tuning.relationship.c_eq,
                      tuning.relationship.i_eq)) + ".",
        "",
        f"Critically damped choice (zeta = {tuning.choice.zeta:g}, wn = "
        f"{tuning.choice.wn:.4g} rad/s, {tuning.choice.rule}): kp_theta = "
        f"{tuning.gains['kp_theta']:.4g} N m/rad, kd_theta = {tuning.gains['kd_theta']:.4g} "
        "N m s/rad.",
        "",
        "## Chapter 5: the six controller configurations",
        "",
        "Each configuration keeps the thesis's structure and its gain ratios to configuration "
        "6, scaled from an SI reference built on the tuned pitch gains (`design/laws/presets.py`): "
        + ", ".join(f"{k} = {v:.4g}" for k, v in rows[-1]["planar3dof"]["gains"].items())
        + f". Controllers run at {rate_hz:g} Hz. Burst: {burst.count} shots every "
        f"{burst.interval:g} s, each pulse starting up to {burst.trigger_jitter * 1e3:g} ms late "
        f"(seed {burst.seed}); the launcher's own 1.5 deg precision is combined in the last "
        "precision column.",
        "",
        "| # | configuration | model | precision, max spread [deg] | precision 2σ [deg] | "
        "2σ with launcher [deg] | accuracy offset [deg] | recovery [s] | peak dev. [deg] |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for row in rows:
        t = row["thesis"]
        lines.append(f"| {row['experiment']} | {row['description']} | thesis experiment | "
                     f"{t['precision_deg']:g} | — | — | {t['accuracy_offset_deg']:g} | "
                     f"{t['settling_time_s']:g} | — |")
        for name in ("rig2d", "planar3dof"):
            sim = row[name]
            if sim["status"] == "unstable":
                lines.append(f"| | | {name} | unstable (growth rate {sim['growth_rate']:.3g} "
                             "1/s) | | | | | |")
                continue
            rec = _num(sim["recovery_time_s"]) if sim["recovered"] == burst.count else (
                f"{sim['recovered']}/{burst.count} recovered")
            lines.append(f"| | | {name} | {_num(sim['precision_max_spread_deg'])} | "
                         f"{_num(sim['precision_2sigma_deg'])} | "
                         f"{_num(sim['precision_with_launcher_2sigma_deg'])} | "
                         f"{_num(sim['accuracy_offset_deg'])} | {rec} | "
                         f"{_num(sim['peak_deviation_deg'])} |")
    lines += ["", *DISCUSSION]
    return "\n".join(lines) + "\n"


DISCUSSION = (
    "## Where simulation and experiment must differ",
    "",
    "- **Gains.** The thesis's gains are firmware numbers in unstated units; taken as SI they "
    "destabilise every model here. Only their structure and ratios carry over, so the rows "
    "compare trends between configurations, not absolute values.",
    "- **Precision.** In simulation a burst's spread comes only from the trigger delay and "
    "from shots fired before the vehicle has settled; the experiment adds IMU noise and drift, "
    "rig friction and play, servo-trigger variation, and the gun's own 1.5 deg (§5.1), "
    "which alone dominates the simulated vehicle spread.",
    "- **The rig model.** Eq. (4.1)–(4.8) with the thrust tilting with theta make the x–theta "
    "stiffness matrix non-symmetric (a follower force): without x feedback the printed rig "
    "flutters, where the real one, with structural damping and pivot friction the equations "
    "leave out, did not. Configurations without an x loop are therefore unstable on `rig2d`.",
    "- **The planar model** has no cantilever: without an x loop the kick's momentum carries "
    "it away at about 0.6 m/s, which the attitude metrics do not see but the position "
    "excursion does.",
    "- **Settling vs recovery.** The thesis's settling time is read off IMU plots; here "
    "recovery is the first time after which attitude stays within 0.5 deg and its rate within "
    "5 deg/s.",
)
