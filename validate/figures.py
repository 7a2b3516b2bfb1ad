"""Figures of a run's ``results.json``: the response through the shot, trigger-jitter sensitivity,
burst patterns on the target and the analogy tables (thesis Figs. 3.16/3.17).

Every figure is built with matplotlib's object API on an Agg canvas (no pyplot state, nothing
shown), from the results dictionary alone, and returned as a :class:`~matplotlib.figure.Figure`.
Each design keeps its colour in every figure (:func:`design_colors`); a design without a
trajectory (a failed one) is left out of the time plots, and an unstable one is drawn dashed
with the axes scaled to the stable designs so that its divergence does not flatten the rest.
Shots are marked by vertical lines at each pulse start (``gid="shot"``).
"""

from __future__ import annotations

import io
import math
import re
from typing import Any, Callable, Mapping, Sequence

import numpy as np
from matplotlib import colormaps
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Circle

from recoilctl.validate.metrics import PLANAR, POSITION_STATES, THREE_AXIS, effort_key

MISSING = "\u2014"
"""How a missing number (JSON null) is shown."""
SHOT_GID = "shot"
"""``gid`` of the vertical lines that mark the shots."""
_TABLE_HEADER = re.compile(r"^(?P<q>\w+) \[(?P<qu>[^\]]*)\]: (?P<r>\w+) \[(?P<ru>[^\]]*)\] "
                           r"\(rows\) \\ (?P<c>\w+) \[(?P<cu>[^\]]*)\] \(columns\)$")
_TABLE_FIGURES = {"zeta": "Fig. 3.16", "wd": "Fig. 3.17"}
_COMMAND_UNITS = (("N", "N^2*s"), ("rad^2/s^2", "rad^4/s^3"))
"""Command unit and the unit of its control effort (:mod:`recoilctl.validate.metrics`)."""


def format_value(value: Any) -> str:
    """The one number format of the report and its figures.

    Floats keep three significant digits, without an exponent from 1e-3 to 1e4 (so 1455.1 shows
    as ``1455``) and with one outside it; integers and strings print as they are, booleans as
    ``yes``/``no``, None (JSON null) as an em dash.
    """
    if value is None:
        return MISSING
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if value == 0.0:
            return "0"
        if not math.isfinite(value):
            return str(value)
        magnitude = math.floor(math.log10(abs(value)))
        if -3 <= magnitude < 4:
            return f"{value:.{max(0, 2 - magnitude)}f}"
        return f"{value:.2e}"
    return str(value)


def png_bytes(fig: Figure, *, dpi: int = 100) -> bytes:
    """The figure as PNG bytes, without the writer's metadata (so no URL rides along)."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, metadata={"Software": None})
    return buf.getvalue()


def design_colors(results: Mapping[str, Any]) -> dict[str, Any]:
    """A fixed colour per design, in the order of ``results["designs"]`` (distinct up to 20)."""
    cmap = colormaps["tab10" if len(results["designs"]) <= 10 else "tab20"]
    return {name: cmap(i % cmap.N) for i, name in enumerate(results["designs"])}


def trajectories(results: Mapping[str, Any]) -> dict[str, dict[str, Any]]:
    """Single-shot trajectory of every design that has one, by design name."""
    out = {}
    for name, design in results["designs"].items():
        single = design.get("single") or {}
        if single.get("trajectory"):
            out[name] = single["trajectory"]
    return out


def attitude_states(states: Sequence[str]) -> tuple[str, ...]:
    """``phi, theta, psi`` for a three-axis plant, ``theta`` for a planar one."""
    if all(a in states for a in THREE_AXIS):
        return THREE_AXIS
    if all(a in states for a in PLANAR):
        return PLANAR
    raise ValueError(f"no attitude among the states {list(states)}")


def _series(values: Sequence[float | None]) -> np.ndarray:
    """A JSON series as floats, null as nan (a gap in the line)."""
    return np.array([np.nan if v is None else v for v in values], dtype=float)


def _figure(nrows: int, ncols: int = 1, *, width: float = 8.0, height: float = 2.4,
            sharex: bool = True) -> tuple[Figure, np.ndarray]:
    fig = Figure(figsize=(width, height * nrows + 0.6), layout="constrained")
    FigureCanvasAgg(fig)
    return fig, fig.subplots(nrows, ncols, squeeze=False, sharex=sharex)


def _mark_shots(ax: Axes, fired: Sequence[float]) -> None:
    for i, t in enumerate(fired):
        ax.axvline(t, color="0.35", linestyle=":", linewidth=1.0, gid=SHOT_GID,
                   label="shot fired" if i == 0 else "_nolegend_")


def fired_times(results: Mapping[str, Any]) -> list[float]:
    """Every distinct pulse start of the designs' single-shot trajectories [s]."""
    return sorted({float(s["fired"]) for traj in trajectories(results).values()
                   for s in traj.get("shots", ())})


def _scale_to_stable(ax: Axes, stable: list[np.ndarray], any_unstable: bool) -> None:
    values = np.concatenate(stable) if stable else np.zeros(0)
    values = values[np.isfinite(values)]
    if any_unstable and values.size:
        lo, hi = float(values.min()), float(values.max())
        pad = 0.1 * (hi - lo) or 0.1 * max(abs(hi), 1.0)
        ax.set_ylim(lo - pad, hi + pad)


def _time_figure(results: Mapping[str, Any], names: Callable[[dict[str, Any]], Sequence[str]],
                 group: str, label: Callable[[str, dict[str, Any]], str],
                 title: str, *, scale: float = 1.0) -> tuple[Figure, dict[str, Axes]]:
    """One subplot per signal, one line per design with a trajectory, the shots marked."""
    trajs = trajectories(results)
    if not trajs:
        raise ValueError("no design has a trajectory to plot")
    first = next(iter(trajs.values()))
    signals = list(names(first))
    colors = design_colors(results)
    fig, axes = _figure(len(signals))
    by_name = {}
    for ax, sig in zip(axes[:, 0], signals):
        stable, unstable = [], False
        for design, traj in trajs.items():
            if sig not in traj[group]:
                continue
            y = _series(traj[group][sig]) * scale
            ok = results["designs"][design]["status"] == "ok"
            ax.plot(_series(traj["t"]), y, color=colors[design], label=design,
                    linestyle="-" if ok else "--", linewidth=1.4)
            if ok:
                stable.append(y)
            unstable |= not ok
        _scale_to_stable(ax, stable, unstable)
        _mark_shots(ax, fired_times(results))
        ax.set_ylabel(label(sig, first))
        ax.grid(True, alpha=0.3)
        by_name[sig] = ax
    axes[-1, 0].set_xlabel("time [s]")
    axes[0, 0].set_title(title)
    axes[0, 0].legend(loc="best", fontsize="small")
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


def attitude_figure(results: Mapping[str, Any]) -> Figure:
    """Attitude [deg] against time [s] for every design through the shot.

    ``theta`` for a planar plant, ``phi, theta, psi`` for a three-axis one; the physical-limit
    OCP's ``theta_deg`` (``results["ocp"]``) is drawn over ``theta`` as the best any controller
    could do.
    """
    fig, axes = _time_figure(
        results, lambda traj: attitude_states(list(traj["states"])), "states",
        lambda name, _: f"{name} [deg]", "Attitude through the shot", scale=180.0 / np.pi)
    ocp = results.get("ocp") or {}
    if ocp.get("t") and ocp.get("theta_deg") and "theta" in axes:
        axes["theta"].plot(_series(ocp["t"]), _series(ocp["theta_deg"]), color="black",
                           linestyle="--", linewidth=1.2, label="OCP limit")
        axes["theta"].legend(loc="best", fontsize="small")
    return fig


def position_figure(results: Mapping[str, Any]) -> Figure:
    """Position ``x, y[, z]`` [m] against time [s] for every design (the position states are
    in metres in every plant; a trajectory's ``units`` are used where given)."""
    fig, _ = _time_figure(
        results, lambda traj: [p for p in POSITION_STATES if p in traj["states"]], "states",
        lambda name, traj: f"{name} [{_unit(traj, name, lambda: 'm')}]",
        "Position through the shot")
    return fig


def commands_figure(results: Mapping[str, Any]) -> Figure:
    """Rotor commands (``F1, F2`` [N], ``gamma1..4`` [rad^2/s^2]) against time [s]; the unit
    is the trajectory's ``units`` entry, else :func:`command_unit`."""
    fig, _ = _time_figure(
        results, lambda traj: list(traj["controls"]), "controls",
        lambda name, traj: f"{name} [{_unit(traj, name, lambda: command_unit(results))}]",
        "Rotor commands through the shot")
    return fig


def jitter_series(results: Mapping[str, Any]) -> dict[str, dict[str, list]]:
    """Per design with jitter runs: ``jitter_ms`` and the two metrics, in jitter order."""
    out = {}
    for name, design in results["designs"].items():
        runs = design.get("jitter") or {}
        if not runs:
            continue
        keys = sorted(runs, key=float)
        out[name] = {"jitter_ms": [float(k) for k in keys],
                     **{m: [runs[k].get(m) for k in keys]
                        for m in ("exit_error_deg", "peak_deviation_deg")}}
    return out


def jitter_figure(results: Mapping[str, Any]) -> Figure:
    """Exit error [deg] and peak deviation [deg] against trigger jitter [ms] per design."""
    series = jitter_series(results)
    if not series:
        raise ValueError("no design has jitter runs")
    colors = design_colors(results)
    fig, axes = _figure(1, 2, width=9.0, height=3.4, sharex=False)
    panels = (("exit_error_deg", "exit error [deg]", "Aim at projectile exit"),
              ("peak_deviation_deg", "peak deviation [deg]", "Peak deviation from the aim"))
    for ax, (key, label, title) in zip(axes[0], panels):
        for name, s in series.items():
            ax.plot(s["jitter_ms"], _series(s[key]), marker="o", color=colors[name], label=name)
        ax.set_xlabel("trigger jitter [ms]")
        ax.set_ylabel(label)
        ax.set_title(title)
        ax.grid(True, alpha=0.3)
    axes[0, 0].legend(loc="best", fontsize="small")
    return fig


def burst_designs(results: Mapping[str, Any]) -> dict[str, dict[str, Any]]:
    """Burst result of every design whose pattern has points, by design name."""
    return {name: d["burst"] for name, d in results["designs"].items()
            if d.get("burst") and d["burst"].get("points")}


def burst_figure(results: Mapping[str, Any]) -> Figure:
    """Predicted shot pattern on the target [m] per design: hits, CEP circle about the mean
    point of impact, and the aim point; accuracy and precision in each title."""
    bursts = burst_designs(results)
    if not bursts:
        raise ValueError("no design has a burst pattern")
    colors = design_colors(results)
    ncols = min(3, len(bursts))
    nrows = math.ceil(len(bursts) / ncols)
    fig = Figure(figsize=(3.6 * ncols, 3.8 * nrows), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(nrows, ncols, squeeze=False)
    for ax in axes.flat[len(bursts):]:
        ax.set_visible(False)
    for ax, (name, burst) in zip(axes.flat, bursts.items()):
        m = burst.get("metrics") or {}
        pts = np.asarray(burst["points"], dtype=float)
        # Small faint dots for a Monte Carlo cloud, larger ones for a handful of hits.
        ax.scatter(pts[:, 0], pts[:, 1], s=16 if len(pts) <= 200 else 4,
                   alpha=float(np.clip(40.0 / len(pts), 0.05, 0.6)), color=colors[name],
                   label="predicted hits", rasterized=True, gid="hits", linewidths=0)
        centre = (m.get("mpi_horizontal_m"), m.get("mpi_vertical_m"))
        if None not in centre:
            ax.plot(*centre, marker="x", color="black", linestyle="none", zorder=4,
                    label="mean point of impact")
            if m.get("cep_m") is not None:
                ax.add_patch(Circle(centre, m["cep_m"], fill=False, edgecolor="black",
                                    linewidth=1.5, zorder=3, label="CEP", gid="cep"))
        ax.plot(0.0, 0.0, marker="+", markersize=14, color="red", linestyle="none", zorder=4,
                label="aim point")
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_xlabel("horizontal [m]")
        ax.set_ylabel("vertical [m]")
        ax.set_title(f"{name}\naccuracy {format_value(m.get('accuracy_offset_deg'))} deg, "
                     f"precision {format_value(m.get('precision_max_spread_deg'))} deg\n"
                     f"CEP {format_value(m.get('cep_m'))} m", fontsize="small")
        ax.grid(True, alpha=0.3)
    handles, labels = axes.flat[0].get_legend_handles_labels()
    legend = fig.legend(handles, labels, loc="outside lower center",
                        ncols=len(labels) if ncols > 1 else 2, fontsize="small")
    for handle in legend.legend_handles:
        handle.set_alpha(1.0)
    return fig


def table_axes(header: str) -> dict[str, str]:
    """Quantity, row and column names and units of an analogy table's header cell."""
    match = _TABLE_HEADER.match(header)
    if match is None:
        raise ValueError(f"not an analogy table header: {header!r}")
    return match.groupdict()


def _edges(centres: np.ndarray) -> np.ndarray:
    """Cell edges around grid values: geometric midpoints on a positive grid."""
    v = np.log(centres) if np.all(centres > 0) else centres
    if v.size == 1:
        mid = np.array([v[0] - 0.5, v[0] + 0.5])
    else:
        inner = 0.5 * (v[1:] + v[:-1])
        mid = np.concatenate([[2 * v[0] - inner[0]], inner, [2 * v[-1] - inner[-1]]])
    return np.exp(mid) if np.all(centres > 0) else mid


def _grid_ticks(axis: Any, values: np.ndarray, most: int = 6) -> None:
    """Ticks at (up to ``most``) grid values, labelled in the report's number format."""
    ticks = values[np.unique(np.linspace(0, len(values) - 1, min(most, len(values)))
                             .round().astype(int))]
    axis.set_ticks(ticks, labels=[format_value(float(v)) for v in ticks])
    axis.set_ticks([], minor=True)


def tuning_figure(results: Mapping[str, Any]) -> Figure:
    """Heat maps of the damping ratio and damped frequency over ``kp_theta`` x ``kd_theta``
    (thesis Figs. 3.16/3.17), one column per fit method, the chosen gains starred."""
    tuning = results.get("tuning")
    if not tuning:
        raise ValueError("results have no tuning")
    tables = {q: tuning["tables"][q] for q in _TABLE_FIGURES if q in tuning["tables"]}
    methods = [m for m in ("thesis", "exact") if any(m in t for t in tables.values())]
    fig = Figure(figsize=(4.6 * len(methods), 3.8 * len(tables)), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(len(tables), len(methods), squeeze=False)
    chosen = (tuning.get("choice") or {}).get("gains") or {}
    for row, (quantity, by_method) in enumerate(tables.items()):
        for col, method in enumerate(methods):
            ax = axes[row, col]
            if method not in by_method:
                ax.set_visible(False)
                continue
            table = by_method[method]
            names = table_axes(table[0][0])
            cols = np.asarray(table[0][1:], dtype=float)
            rows = np.asarray([r[0] for r in table[1:]], dtype=float)
            values = np.ma.masked_invalid(np.array([_series(r[1:]) for r in table[1:]]))
            mesh = ax.pcolormesh(_edges(cols), _edges(rows), values, cmap="viridis")
            if np.all(cols > 0) and np.all(rows > 0):
                ax.set_xscale("log")
                ax.set_yscale("log")
            _grid_ticks(ax.xaxis, cols)
            _grid_ticks(ax.yaxis, rows)
            if names["c"] in chosen and names["r"] in chosen:
                ax.plot(chosen[names["c"]], chosen[names["r"]], marker="*", markersize=14,
                        color="red", markeredgecolor="white", linestyle="none",
                        label="chosen gains")
                ax.legend(loc="upper right", fontsize="x-small")
            fig.colorbar(mesh, ax=ax, label=f"{names['q']} [{names['qu']}]")
            ax.set_xlabel(f"{names['c']} [{names['cu']}]")
            ax.set_ylabel(f"{names['r']} [{names['ru']}]")
            ax.set_title(f"{quantity}, {method} fit ({_TABLE_FIGURES[quantity]})",
                         fontsize="small")
    return fig
