"""Figures of the single shot against time: attitude (with the physical-limit OCP), position
and rotor commands, one line per featured design (:func:`~recoilctl.report.standing.featured`:
the verdict's design and the best baseline of each family) or, with ``every=True``, per
design that has a trajectory.

Each design keeps its colour (:func:`~recoilctl.report.canvas.design_colors`) and the
verdict's design (:func:`~recoilctl.report.standing.lead_design`) is drawn thick, on top; a
design without a trajectory is left out, one whose single shot diverged is drawn dashed with
the axes scaled to the others so that its divergence does not flatten them. Shots are marked
by vertical lines at each pulse start (``gid="shot"``).
"""

from __future__ import annotations

from typing import Any, Callable, Mapping, Sequence

import numpy as np
from matplotlib import patheffects
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from recoilctl.ocp.limit.aim_error import THREE_AXIS
from recoilctl.report.canvas import design_colors, figure_legend, new_figure, series
from recoilctl.report.standing import featured, lead_design
from recoilctl.report.status import parse_status
from recoilctl.validate.metrics import POSITION_STATES, effort_key
from recoilctl.validate.pointing import PLANAR

SHOT_GID = "shot"
"""``gid`` of the vertical lines that mark the shots."""
_OUTLINE = [patheffects.Stroke(linewidth=4.0, foreground="0.1"), patheffects.Normal()]
"""A dark outline that picks the verdict's design out of the other lines."""
_COMMAND_UNITS = (("N", "N^2*s"), ("rad^2/s^2", "rad^4/s^3"))
"""Command unit and the unit of its control effort (:mod:`recoilctl.validate.metrics`)."""


def trajectories(results: Mapping[str, Any], *, every: bool = True
                 ) -> dict[str, dict[str, Any]]:
    """Single-shot trajectory by design name, in the results' order: of every design that has
    one, or (``every=False``) of the :func:`~recoilctl.report.standing.featured` ones."""
    chosen = None if every else set(featured(results))
    out = {}
    for name, design in results["designs"].items():
        single = design.get("single") or {}
        if single.get("trajectory") and (chosen is None or name in chosen):
            out[name] = single["trajectory"]
    return out


def attitude_states(states: Sequence[str], aim: Sequence[str] = ()) -> tuple[str, ...]:
    """The plant's aim states when the results name them (``aim_states``), else ``phi, theta,
    psi`` for a three-axis plant and ``theta`` for a planar one."""
    if aim:
        return tuple(aim)
    if all(a in states for a in THREE_AXIS):
        return THREE_AXIS
    if all(a in states for a in PLANAR):
        return PLANAR
    raise ValueError(f"no attitude among the states {list(states)}")


def fired_times(results: Mapping[str, Any]) -> list[float]:
    """Every distinct pulse start of the designs' single-shot trajectories [s]."""
    return sorted({float(s["fired"]) for traj in trajectories(results).values()
                   for s in traj.get("shots", ())})


def _mark_shots(ax: Axes, fired: Sequence[float]) -> None:
    for i, t in enumerate(fired):
        ax.axvline(t, color="0.35", linestyle=":", linewidth=1.0, gid=SHOT_GID,
                   label="shot fired" if i == 0 else "_nolegend_")


def _scale_to_stable(ax: Axes, stable: list[np.ndarray], any_unstable: bool) -> None:
    values = np.concatenate(stable) if stable else np.zeros(0)
    values = values[np.isfinite(values)]
    if any_unstable and values.size:
        lo, hi = float(values.min()), float(values.max())
        pad = 0.1 * (hi - lo) or 0.1 * max(abs(hi), 1.0)
        ax.set_ylim(lo - pad, hi + pad)


def _time_figure(results: Mapping[str, Any], names: Callable[[dict[str, Any]], Sequence[str]],
                 group: str, label: Callable[[str, dict[str, Any]], str],
                 title: str, *, every: bool, scale: float = 1.0
                 ) -> tuple[Figure, dict[str, Axes]]:
    """One subplot per signal, one line per design drawn (:func:`trajectories`), the shots
    marked."""
    trajs = trajectories(results, every=every)
    if not trajs:
        raise ValueError("no design has a trajectory to plot")
    first = next(iter(trajs.values()))
    signals = list(names(first))
    colors = design_colors(results)
    best = lead_design(results)
    # Tall enough for the legend beside the axes: one row per design, the shots, the OCP.
    fig = new_figure(9.5, max(2.4 * len(signals) + 0.6, 0.22 * (len(trajs) + 2) + 0.8))
    axes = fig.subplots(len(signals), 1, squeeze=False, sharex=True)[:, 0]
    by_name = {}
    for ax, sig in zip(axes, signals):
        stable, unstable = [], False
        for design, traj in trajs.items():
            if sig not in traj[group]:
                continue
            y = series(traj[group][sig]) * scale
            held = parse_status(results["designs"][design].get("status")).single_shot_held
            ax.plot(series(traj["t"]), y, color=colors[design], label=design,
                    linestyle="-" if held else "--", linewidth=2.2 if design == best else 1.4,
                    zorder=3 if design == best else 2,
                    path_effects=_OUTLINE if design == best else None)
            if held:
                stable.append(y)
            unstable |= not held
        _scale_to_stable(ax, stable, unstable)
        _mark_shots(ax, fired_times(results))
        ax.set_ylabel(label(sig, first))
        ax.grid(True, alpha=0.3)
        by_name[sig] = ax
    axes[-1].set_xlabel("time [s]")
    fig.suptitle(title)
    return fig, by_name


def command_unit(results: Mapping[str, Any]) -> str:
    """Unit of the rotor commands, read off the control-effort key of the designs' metrics
    (``control_effort_N2s``: N, ``control_effort_rad4_s3``: rad^2/s^2)."""
    by_key = {effort_key(effort): unit for unit, effort in _COMMAND_UNITS}
    for design in results["designs"].values():
        for key in ((design.get("single") or {}).get("metrics") or {}):
            if key in by_key:
                return by_key[key]
    raise ValueError("no design's metrics name the command unit (control_effort_<unit>)")


def _unit(traj: Mapping[str, Any], name: str, default: Callable[[], str]) -> str:
    """A signal's unit from the trajectory's ``units``, else ``default()``."""
    units = traj.get("units") or {}
    return units[name] if name in units else default()


def attitude_figure(results: Mapping[str, Any], *, every: bool = False) -> Figure:
    """Attitude [deg] against time [s] through the shot, of the featured designs (of every
    design with ``every=True``).

    ``theta`` for a planar plant, ``phi, theta, psi`` for a three-axis one; the physical-limit
    OCP's ``theta_deg`` (``results["ocp"]``) is drawn over ``theta`` as the best any controller
    could do.
    """
    fig, axes = _time_figure(
        results, lambda traj: attitude_states(list(traj["states"]), traj.get("aim_states", ())),
        "states",
        lambda name, _: f"{name} [deg]", "Attitude through the shot", every=every,
        scale=180.0 / np.pi)
    ocp = results.get("ocp") or {}
    if ocp.get("t") and ocp.get("theta_deg") and "theta" in axes:
        axes["theta"].plot(series(ocp["t"]), series(ocp["theta_deg"]), color="black",
                           linestyle="--", linewidth=1.2, label="OCP limit", zorder=4)
    figure_legend(fig, axes.values())
    return fig


def position_figure(results: Mapping[str, Any], *, every: bool = False) -> Figure:
    """Position ``x, y[, z]`` [m] against time [s] of the featured designs (of every design
    with ``every=True``; the position states are in metres in every plant, a trajectory's
    ``units`` are used where given)."""
    fig, _ = _time_figure(
        results, lambda traj: [p for p in POSITION_STATES if p in traj["states"]], "states",
        lambda name, traj: f"{name} [{_unit(traj, name, lambda: 'm')}]",
        "Position through the shot", every=every)
    figure_legend(fig, fig.axes)
    return fig


def commands_figure(results: Mapping[str, Any], *, every: bool = False) -> Figure:
    """Rotor commands (``F1, F2`` [N], ``gamma1..4`` [rad^2/s^2]) against time [s] of the
    featured designs (of every design with ``every=True``); the unit is the trajectory's
    ``units`` entry, else :func:`command_unit`."""
    fig, _ = _time_figure(
        results, lambda traj: list(traj["controls"]), "controls",
        lambda name, traj: f"{name} [{_unit(traj, name, lambda: command_unit(results))}]",
        "Rotor commands through the shot", every=every)
    figure_legend(fig, fig.axes)
    return fig
