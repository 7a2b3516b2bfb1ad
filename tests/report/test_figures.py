"""The report's figures show what they claim: one line per design with its data, the shots
marked, units on every axis, the burst pattern's hits and CEP, the tuning grids as heat maps."""

from __future__ import annotations

import copy

import numpy as np
import pytest
from matplotlib import colormaps
from matplotlib.patches import Circle

from recoilctl import report as figs
from recoilctl.report import SHOT_GID, format_value
from recoilctl.report.canvas import design_colors


def _design_lines(ax, results):
    return [ln for ln in ax.get_lines() if ln.get_label() in results["designs"]]


def _shot_lines(ax):
    return [ln for ln in ax.get_lines() if ln.get_gid() == SHOT_GID]


def test_attitude_figure_one_line_per_design_and_the_shot_marked(results):
    fig = figs.attitude_figure(results)
    (ax,) = fig.axes
    assert ax.get_ylabel() == "theta [deg]" and ax.get_xlabel() == "time [s]"
    lines = _design_lines(ax, results)
    assert [ln.get_label() for ln in lines] == ["pid_thesis", "mpc_preview"]
    traj = results["designs"]["pid_thesis"]["single"]["trajectory"]
    np.testing.assert_allclose(lines[0].get_ydata(), np.degrees(traj["states"]["theta"]),
                               rtol=1e-12)
    (shot,) = _shot_lines(ax)
    assert shot.get_xdata()[0] == traj["shots"][0]["fired"]
    assert [ln for ln in ax.get_lines() if ln.get_label() == "OCP limit"]


@pytest.mark.parametrize("builder, labels", [
    (figs.position_figure, ["x [m]", "y [m]"]), (figs.commands_figure, ["F1 [N]", "F2 [N]"])])
def test_planar_time_figures_label_every_signal_with_its_unit(results, builder, labels):
    fig = builder(results)
    assert [ax.get_ylabel() for ax in fig.axes] == labels
    assert fig.axes[-1].get_xlabel() == "time [s]"
    for ax in fig.axes:
        assert len(_design_lines(ax, results)) == 2 and len(_shot_lines(ax)) == 1


def test_units_default_when_the_trajectory_has_none(results):
    bare = copy.deepcopy(results)
    for traj in figs.trajectories(bare).values():
        del traj["units"]
    assert [ax.get_ylabel() for ax in figs.position_figure(bare).axes] == ["x [m]", "y [m]"]
    # The command unit follows from the effort key the metrics carry (N^2*s -> N).
    assert [ax.get_ylabel() for ax in figs.commands_figure(bare).axes] == ["F1 [N]", "F2 [N]"]
    for design in bare["designs"].values():
        if design["single"]:
            metrics = design["single"]["metrics"]
            metrics["control_effort_rad4_s3"] = metrics.pop("control_effort_N2s")
    assert figs.command_unit(bare) == "rad^2/s^2"


def _quad(results: dict) -> dict:
    """The fixture as a three-axis plant with two shots."""
    quad = copy.deepcopy(results)
    for design in quad["designs"].values():
        if not design["single"]:
            continue
        traj = design["single"]["trajectory"]
        st, n = traj["states"], len(traj["t"])
        traj["states"] = {"x": st["x"], "y": st["y"], "z": [0.0] * n, "phi": st["theta"],
                          "theta": st["theta"], "psi": [0.0] * n}
        traj["controls"] = {f"gamma{i}": traj["controls"]["F1"] for i in range(1, 5)}
        traj["units"] = {"x": "m", "y": "m", "z": "m", "phi": "rad", "theta": "rad",
                         "psi": "rad"} | {f"gamma{i}": "rad^2/s^2" for i in range(1, 5)}
        traj["shots"].append(dict(traj["shots"][0], commanded=1.0, fired=1.0))
    return quad


def test_three_axis_figures(results):
    quad = _quad(results)
    att = figs.attitude_figure(quad)
    assert [ax.get_ylabel() for ax in att.axes] == ["phi [deg]", "theta [deg]", "psi [deg]"]
    assert [len(_shot_lines(ax)) for ax in att.axes] == [2, 2, 2]
    assert [ax.get_ylabel() for ax in figs.position_figure(quad).axes] \
        == ["x [m]", "y [m]", "z [m]"]
    cmd = figs.commands_figure(quad)
    assert [ax.get_ylabel() for ax in cmd.axes] == [f"gamma{i} [rad^2/s^2]" for i in range(1, 5)]
    assert all(len(_design_lines(ax, quad)) == 2 for ax in cmd.axes)


def test_unstable_design_does_not_set_the_scale(results):
    diverged = copy.deepcopy(results)
    mpc = diverged["designs"]["mpc_preview"]
    mpc["status"] = "unstable"
    theta = mpc["single"]["trajectory"]["states"]["theta"]
    mpc["single"]["trajectory"]["states"]["theta"] = [v + 100.0 * i for i, v in
                                                      enumerate(theta)]
    diverged["ocp"] = None
    # An unstable design is never featured; the figure of every design draws it.
    assert "mpc_preview" not in [ln.get_label() for ln in
                                 figs.attitude_figure(diverged).axes[0].get_lines()]
    (ax,) = figs.attitude_figure(diverged, every=True).axes
    stable = np.degrees(results["designs"]["pid_thesis"]["single"]["trajectory"]["states"]
                        ["theta"])
    lo, hi = ax.get_ylim()
    assert lo <= stable.min() and hi >= stable.max() and hi < 2 * stable.max()
    assert _design_lines(ax, diverged)[1].get_linestyle() == "--"


def test_jitter_figure_plots_both_metrics_against_jitter(results):
    fig = figs.jitter_figure(results)
    left, right = fig.axes
    assert left.get_xlabel() == right.get_xlabel() == "trigger jitter [ms]"
    assert (left.get_ylabel(), right.get_ylabel()) == ("exit error [deg]",
                                                       "peak deviation [deg]")
    for ax, key in ((left, "exit_error_deg"), (right, "peak_deviation_deg")):
        lines = _design_lines(ax, results)
        assert [ln.get_label() for ln in lines] == ["pid_thesis", "mpc_preview"]
        for ln in lines:
            runs = results["designs"][ln.get_label()]["jitter"]
            np.testing.assert_array_equal(ln.get_xdata(), [0.0, 1.0, 2.0, 5.0])
            np.testing.assert_array_equal(ln.get_ydata(), [runs[k][key] for k in "0125"])


def test_burst_figure_shows_every_hit_the_cep_and_the_aim(results):
    fig = figs.burst_figure(results)
    axes = [ax for ax in fig.axes if ax.get_visible()]
    assert len(axes) == 2
    for ax, name in zip(axes, ("pid_thesis", "mpc_preview")):
        burst = results["designs"][name]["burst"]
        m = burst["metrics"]
        (hits,) = [c for c in ax.collections if c.get_gid() == "hits"]
        np.testing.assert_allclose(hits.get_offsets(), burst["points"], rtol=1e-12)
        assert len(burst["points"]) == 10
        (cep,) = [p for p in ax.patches if isinstance(p, Circle)]
        assert cep.get_radius() == m["cep_m"]
        assert cep.center == (m["mpi_horizontal_m"], m["mpi_vertical_m"])
        (aim,) = [ln for ln in ax.get_lines() if ln.get_label() == "aim point"]
        assert (aim.get_xdata()[0], aim.get_ydata()[0]) == (0.0, 0.0)
        assert (ax.get_xlabel(), ax.get_ylabel()) == ("horizontal [m]", "vertical [m]")
        assert format_value(m["accuracy_offset_deg"]) in ax.get_title()
        assert format_value(m["precision_max_spread_deg"]) in ax.get_title()


def test_tuning_heat_maps_are_the_tables(results):
    fig = figs.tuning_figure(results)
    maps = [ax for ax in fig.axes if ax.collections and ax.get_xlabel()]
    assert len(maps) == 4
    tables = results["tuning"]["tables"]
    for ax, (q, method) in zip(maps, [("zeta", "thesis"), ("zeta", "exact"),
                                      ("wd", "thesis"), ("wd", "exact")]):
        assert ax.get_xlabel() == "kd_theta [N*m*s/rad]"
        assert ax.get_ylabel() == "kp_theta [N*m/rad]"
        assert q in ax.get_title() and method in ax.get_title()
        shown = ax.collections[0].get_array()
        table = np.array([[np.nan if v is None else v for v in row[1:]]
                          for row in tables[q][method][1:]])
        np.testing.assert_array_equal(np.ma.getmaskarray(shown).reshape(table.shape),
                                      np.isnan(table))
        np.testing.assert_allclose(np.ma.filled(shown, np.nan).reshape(table.shape), table,
                                   rtol=1e-12)
    colorbars = [ax.get_ylabel() for ax in fig.axes if ax not in maps]
    assert colorbars == ["zeta [1]", "zeta [1]", "wd [rad/s]", "wd [rad/s]"]


@pytest.mark.parametrize("builder", [figs.attitude_figure, figs.position_figure,
                                     figs.commands_figure, figs.jitter_figure])
def test_one_legend_beside_the_axes_names_each_design_once(results, builder):
    fig = builder(results)
    assert all(ax.get_legend() is None for ax in fig.axes)  # no legend over the data
    (legend,) = fig.legends
    labels = [t.get_text() for t in legend.get_texts()]
    assert [x for x in labels if x in results["designs"]] == ["pid_thesis", "mpc_preview"]
    assert len(labels) == len(set(labels))
    fig.canvas.draw()
    box = legend.get_window_extent()
    for ax in fig.axes:
        assert not box.overlaps(ax.get_window_extent())


def test_the_verdicts_best_design_stands_out(results):
    (ax,) = figs.attitude_figure(results).axes
    width = {ln.get_label(): ln.get_linewidth() for ln in _design_lines(ax, results)}
    assert results["verdict"]["best"] == "mpc_preview"
    assert width["mpc_preview"] > width["pid_thesis"]


def test_design_colours_stay_distinct_past_ten_designs():
    colours = design_colors({"designs": {f"d{i}": {} for i in range(20)}})
    assert len(set(colours.values())) == 20
    # Neighbours differ in hue: the second design takes the second strong colour, not the
    # first one's light companion.
    tab20 = colormaps["tab20"]
    assert (colours["d0"], colours["d1"], colours["d10"]) == (tab20(0), tab20(2), tab20(1))
