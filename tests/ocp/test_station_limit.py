"""The station-keeping burst OCP: its bounds hold at the optimum, and shots far apart cost no
more station than one shot alone (the vehicle settles between them)."""

from __future__ import annotations

import pytest

from recoilctl.ocp.plants import planar3dof
from recoilctl.ocp.recoil.launcher import preset
from recoilctl.ocp.recoil.mount import recoil_input
from recoilctl.ocp.limit.station_burst import BURST_SETTINGS, station_burst
from recoilctl.ocp.limit.transcription import TranscriptionSettings
from recoilctl.ocp.plants.trim import operating_point
from recoilctl.validate.firing import FiringSearch
from recoilctl.validate.limit_firing import limit_firing_interval
from recoilctl.validate.requirements import Requirements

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


def test_the_monotone_barrier_reaches_the_adaptive_ones_optimum(single):
    """The burst's barrier settings change IPOPT's path, not where it ends: IPOPT's adaptive
    update reaches the same optimum of the single shot (to 1e-4: the optimum's r moves by
    1e-5 relative within IPOPT's tolerance, 2e-6 on the default study's bursts)."""
    assert BURST_SETTINGS.mu_strategy == "monotone"
    adaptive = solve((0.5,), settings=TranscriptionSettings())
    assert single.success and adaptive.success
    assert single.station_excursion_m == pytest.approx(adaptive.station_excursion_m, rel=1e-4)
    assert single.max_tilt_deg == pytest.approx(adaptive.max_tilt_deg, rel=1e-4)


def test_a_tighter_tilt_bound_costs_station(single):
    tight = station_burst(MODEL, OP, pulse=PISTOL, recoil_input=recoil_input(MODEL, offset=0.05),
                          shots=(0.5,), settle=0.5, rate_hz=250.0, output_dt=4e-3,
                          **dict(BOUNDS, max_tilt_deg=5.0))
    assert tight.success and tight.max_tilt_deg <= 5.0
    assert tight.station_excursion_m > single.station_excursion_m


def test_the_limits_firing_interval_is_the_shortest_feasible_burst():
    """Two 2-shot bursts, 0.6 s and 0.2 s apart: the wider one keeps station easily, the
    closer one needs more; the search reports the shortest that meets the requirements, and
    the requirements' bounds (a 0.03 deg exit here) are the OCP's constraints."""
    search = FiringSearch(shots=2, shortest_s=0.2, longest_s=0.6, resolution_s=0.4)
    required = Requirements(exit_tol_deg=0.03)
    f = limit_firing_interval(MODEL, OP, pulse=PISTOL,
                              recoil_input=recoil_input(MODEL, offset=0.05), first_shot=0.5,
                              rate_hz=250.0, requirements=required, search=search,
                              output_dt=4e-3)
    (wide, at_wide), (close, at_close) = f.evaluations
    assert (wide, close) == (0.6, 0.2)
    assert at_wide.meets and at_close.station_excursion_m > at_wide.station_excursion_m
    assert at_close.meets == (at_close.station_excursion_m <= required.station_m)
    assert f.interval_s == (0.2 if at_close.meets else 0.6)
    for _, c in f.evaluations:
        assert c.exit_error_deg <= 0.03 and c.max_tilt_deg <= 20.0
