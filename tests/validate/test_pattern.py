"""Burst statistics: closed-form spreads and the Monte Carlo pattern's Rayleigh statistics."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from recoilctl.validate.metrics import ShotMetrics
from recoilctl.validate.pattern import (burst_statistics, group_statistics, launcher_sigma_deg,
                                        max_spread_deg, unit_directions)

D = 1.76


def test_launcher_sigma_from_the_group_diameter():
    # 1.5 deg across the 95 % circle: radius 0.75 deg = sigma * sqrt(-2 ln 0.05).
    np.testing.assert_allclose(launcher_sigma_deg(1.5), 0.75 / np.sqrt(2 * np.log(20)),
                               rtol=1e-12)
    # A radius of two sigma holds 1 - e^-2 of a circular Gaussian group.
    np.testing.assert_allclose(launcher_sigma_deg(4.0, coverage=1 - np.exp(-2)), 1.0,
                               rtol=1e-12)


def test_cep_of_pure_gaussian_dispersion_is_the_rayleigh_median():
    sigma = 0.8
    dispersion = 2 * sigma * np.sqrt(2 * np.log(20))
    g = group_statistics([0.0], [0.0], dispersion_deg=dispersion, target_distance=D,
                         n_monte_carlo=40000, seed=3)
    np.testing.assert_allclose(g.launcher_sigma_deg, sigma, rtol=1e-12)
    np.testing.assert_allclose(g.cep_m, np.radians(sigma) * np.sqrt(2 * np.log(2)) * D,
                               rtol=0.02)
    np.testing.assert_allclose(g.cep_deg, sigma * np.sqrt(2 * np.log(2)), rtol=0.02)
    # Both axes spread by sigma D, the mean point of impact within a few standard errors.
    np.testing.assert_allclose(g.points.std(axis=0), np.radians(sigma) * D, rtol=0.02)
    assert g.mpi_offset_m < 4 * np.radians(sigma) * D / np.sqrt(40000)


@pytest.mark.parametrize("sigma", [0.8, 15.0])
def test_launcher_group_diameter_holds_its_coverage(sigma):
    # The 95 % circle of the ground group is the stated diameter seen from the muzzle, also
    # for wide cones where a small-angle perturbation would be visibly off.
    dispersion = 2 * sigma * np.sqrt(2 * np.log(20))
    g = group_statistics([0.0], [0.0], dispersion_deg=dispersion, target_distance=D,
                         n_monte_carlo=40000, seed=4)
    radius = D * np.tan(np.radians(dispersion / 2))
    np.testing.assert_allclose(np.mean(np.hypot(*g.points.T) <= radius), 0.95, atol=0.005)


def test_pattern_is_reproducible_with_its_seed():
    a = group_statistics([0.2, -0.3], [0.0, 0.1], n_monte_carlo=500, seed=7)
    b = group_statistics([0.2, -0.3], [0.0, 0.1], n_monte_carlo=500, seed=7)
    c = group_statistics([0.2, -0.3], [0.0, 0.1], n_monte_carlo=500, seed=8)
    np.testing.assert_array_equal(a.points, b.points)
    assert a.as_dict() == b.as_dict()
    assert not np.array_equal(a.points, c.points)


def test_without_launcher_dispersion_hits_are_the_exit_directions_on_the_target():
    el, az = np.array([-0.5, 1.0, 0.3]), np.array([0.0, 0.7, -1.2])
    g = group_statistics(el, az, dispersion_deg=0.0, target_distance=D, n_monte_carlo=3)
    e, a = np.radians(el), np.radians(az)
    np.testing.assert_allclose(g.points, D * np.column_stack([np.tan(a), np.tan(e) / np.cos(a)]),
                               rtol=1e-12)


def haversine_deg(el1, az1, el2, az2):
    """Great-circle angle between (elevation, azimuth) directions, by the haversine formula."""
    p1, p2, la1, la2 = map(np.radians, (el1, el2, az1, az2))
    h = np.sin((p2 - p1) / 2) ** 2 + np.cos(p1) * np.cos(p2) * np.sin((la2 - la1) / 2) ** 2
    return np.degrees(2 * np.arcsin(np.sqrt(h)))


def test_max_spread_of_known_directions():
    el, az = np.array([0.0, 1.0, -0.5, 0.2]), np.array([0.0, -0.8, 0.4, 1.5])
    expected = max(haversine_deg(el[i], az[i], el[j], az[j])
                   for i in range(4) for j in range(i + 1, 4))
    np.testing.assert_allclose(max_spread_deg(unit_directions(el, az)), expected, rtol=1e-9)
    g = group_statistics(el, az, n_monte_carlo=10)
    np.testing.assert_allclose(g.precision_max_spread_deg, expected, rtol=1e-9)
    assert max_spread_deg(unit_directions([0.4], [0.0])) == 0.0


@settings(max_examples=30, deadline=None)
@given(st.lists(st.floats(-10, 10), min_size=1, max_size=12))
def test_planar_accuracy_and_precision(errors):
    # Exit errors in the pitch plane only: directions on a circle at angles e_i.
    e = np.radians(errors)
    mean = np.arctan2(np.mean(np.sin(e)), np.mean(np.cos(e)))
    g = group_statistics(errors, np.zeros(len(errors)), n_monte_carlo=10)
    np.testing.assert_allclose(g.precision_max_spread_deg, np.ptp(errors), rtol=1e-9,
                               atol=1e-12)
    np.testing.assert_allclose(g.accuracy_offset_deg, abs(np.degrees(mean)), rtol=1e-9,
                               atol=1e-12)
    np.testing.assert_allclose(g.accuracy_elevation_deg, np.degrees(mean), rtol=1e-9,
                               atol=1e-12)
    np.testing.assert_allclose(g.precision_2sigma_deg,
                               2 * np.degrees(np.sqrt(np.mean((e - mean) ** 2))), rtol=1e-9,
                               atol=1e-12)


def test_a_burst_that_goes_low_moves_the_mean_point_of_impact_down():
    # Every shot 0.5 deg low (thesis §5.1.1 on the rig), the launcher's 1.5 deg around it.
    g = group_statistics(np.full(5, -0.5), np.zeros(5), n_monte_carlo=20000, seed=1)
    sigma = np.radians(launcher_sigma_deg(1.5)) * D
    np.testing.assert_allclose(g.mpi_m, (0.0, -D * np.tan(np.radians(0.5))), rtol=0,
                               atol=4 * sigma / np.sqrt(20000))
    np.testing.assert_allclose(g.accuracy_offset_deg, 0.5, rtol=1e-12)
    assert g.precision_max_spread_deg == pytest.approx(0.0, abs=1e-12)
    # The launcher's own dispersion alone sets the group: its Rayleigh median.
    np.testing.assert_allclose(g.cep_m, sigma * np.sqrt(2 * np.log(2)), rtol=0.03)
    assert set(g.as_dict()) >= {"accuracy_offset_deg", "precision_max_spread_deg",
                                "precision_2sigma_deg", "cep_m", "cep_deg", "mpi_offset_m",
                                "target_distance_m", "n_shots", "n_monte_carlo", "seed"}


def shot(status="ok", elevation=0.0):
    number = None if status != "ok" else 0.0
    return ShotMetrics(shot=0, fired_s=0.5, status=status, window_s=(0.25, 3.0),
                       exit_error_deg=number if number is None else abs(elevation),
                       exit_elevation_deg=number if number is None else elevation,
                       exit_azimuth_deg=number, peak_deviation_deg=number,
                       recovery_time_s=number, recovered=status == "ok",
                       recovery_time_inner_s=number, recovered_inner=status == "ok",
                       peak_position_excursion_m=number, final_position_excursion_m=number,
                       control_effort=number, control_effort_unit="N^2*s",
                       saturation_time_s=number)


def test_burst_statistics_of_shot_metrics():
    b = burst_statistics([shot(elevation=-0.2), shot(elevation=0.4)], n_monte_carlo=100)
    assert b.status == "ok" and b.n_shots == 2 and b.points.shape == (100, 2)
    np.testing.assert_allclose(b.precision_max_spread_deg, 0.6, rtol=1e-9)


def test_unstable_burst_has_no_numbers():
    b = burst_statistics([shot(), shot("unstable")])
    d = b.as_dict()
    assert d["status"] == "unstable" and d["n_shots"] == 2
    assert d["cep_m"] is None and d["accuracy_offset_deg"] is None
    assert b.points.shape == (0, 2)
