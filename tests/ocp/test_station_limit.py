"""The station-keeping burst OCP: its bounds hold at the optimum, and shots far apart cost no
more station than one shot alone (the vehicle settles between them)."""

from __future__ import annotations

import pytest

from recoilctl.ocp import planar3dof, quad3d
from recoilctl.ocp.launcher import preset
from recoilctl.ocp.mount import recoil_input
from recoilctl.ocp.station_limit import station_burst
from recoilctl.ocp.trim import operating_point

MODEL = planar3dof.build()
OP = operating_point(MODEL)
PISTOL = preset("thesis-32acp").pulse()
BOUNDS = dict(exit_tol_deg=0.05, max_tilt_deg=20.0, recovery_tol_deg=0.5,
              recovery_tol_rate_deg_s=5.0)


def solve(shots, **kw):
    return station_burst(MODEL, OP, pulse=PISTOL, recoil_input=recoil_input(MODEL, offset=0.05),
                         shots=shots, settle=kw.pop("settle", 0.5), rate_hz=250.0,
                         output_dt=4e-3, **BOUNDS, **kw)


@pytest.fixture(scope="module")
def single():
    return solve((0.5,))


def test_burst_far_apart_is_the_single_shot_twice(single):
    """1.2 s between shots: the first shot's excursion has settled (the single shot's optimum
    holds its station within the bound long before), so the burst's optimum is the single
    shot's, to the solver's tolerance (nodes on the 4 ms controller samples)."""
    pair = solve((0.5, 1.7))
    assert single.success and pair.success
    assert pair.station_excursion_m == pytest.approx(single.station_excursion_m, rel=0.02,
                                                     abs=1e-3)
    for sol in (single, pair):
        assert sol.exit_error_deg <= BOUNDS["exit_tol_deg"]
        assert sol.max_tilt_deg <= BOUNDS["max_tilt_deg"]
    # the recoil's momentum, 1.3 N s on 2.18 kg, has to be braked: it costs some station
    assert single.station_excursion_m > 0.005


def test_a_tighter_tilt_bound_costs_station(single):
    tight = station_burst(MODEL, OP, pulse=PISTOL, recoil_input=recoil_input(MODEL, offset=0.05),
                          shots=(0.5,), settle=0.5, rate_hz=250.0, output_dt=4e-3,
                          **dict(BOUNDS, max_tilt_deg=5.0))
    assert tight.success and tight.max_tilt_deg <= 5.0
    assert tight.station_excursion_m > single.station_excursion_m


def test_three_axis_plants_are_refused():
    model = quad3d.build()
    with pytest.raises(ValueError, match="planar plant"):
        station_burst(model, operating_point(model), pulse=PISTOL,
                      recoil_input=recoil_input(model), shots=(0.5,), settle=0.5,
                      rate_hz=250.0, **BOUNDS)
