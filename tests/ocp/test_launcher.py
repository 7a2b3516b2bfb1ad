"""Launcher helpers against closed forms and thesis §2.6 numbers; presets against their targets."""

import dataclasses
import re

import numpy as np
import pytest
from scipy.integrate import quad

from recoilctl.ocp.recoil.launcher import (FOOT, GRAIN, PRESETS, Launcher, barrel_time, drop,
                                           free_recoil_momentum, preset, time_of_flight,
                                           trunnion_force, trunnion_force_imperial)
from recoilctl.ocp.recoil.pulse import ANALYTIC_SHAPES, RecoilError, pulse

POUND = 0.45359237  # kg, exact
POUND_FORCE = POUND * 9.80665  # N, exact
G0_FPS2 = 9.80665 / 0.3048  # standard gravity [ft/s^2], unrounded


def test_free_recoil_momentum_is_sum_of_momenta():
    np.testing.assert_allclose(free_recoil_momentum(0.004, 300.0, 0.0002, 1200.0),
                               0.004 * 300.0 + 0.0002 * 1200.0, rtol=1e-15)
    assert free_recoil_momentum(0.003, 90.0) == 0.003 * 90.0


def test_trunnion_force_absorbs_free_recoil_energy_over_recoil_length():
    args = dict(projectile_mass=0.0039, muzzle_velocity=300.0, charge_mass=0.00013,
                gas_velocity=1219.2)
    m_g, length = 0.68, 0.02
    force = trunnion_force(**args, recoiling_mass=m_g, recoil_length=length)
    recoil_velocity = free_recoil_momentum(**args) / m_g
    np.testing.assert_allclose(force * length, 0.5 * m_g * recoil_velocity**2, rtol=1e-14)


@pytest.mark.parametrize("g, rtol", [(G0_FPS2, 1e-12), (32.174, 2e-6)])
def test_trunnion_force_imperial_matches_si_form(g, rtol):
    w_p, v_p, w_c, v_c, w_g, length = 0.00857, 984.0, 0.00029, 4000.0, 1.5, 0.066
    imperial_lbf = trunnion_force_imperial(w_p, v_p, w_c, v_c, w_g, length, g=g)
    si_n = trunnion_force(w_p * POUND, v_p * FOOT, w_c * POUND, v_c * FOOT, w_g * POUND,
                          length * FOOT)
    np.testing.assert_allclose(imperial_lbf * POUND_FORCE, si_n, rtol=rtol)


def test_thesis_flight_time_and_drop():
    """Thesis §2.6: 18 m at 300 m/s takes 0.06 s and the bullet sinks 17.658 mm."""
    np.testing.assert_allclose(time_of_flight(18.0, 300.0), 0.06, rtol=1e-12)
    np.testing.assert_allclose(drop(18.0, 300.0), 17.658e-3, rtol=1e-12)


def test_thesis_barrel_time_vs_uniform_acceleration():
    """Thesis §2.6 prints 0.00059285 s, but 2 L / v for 91.44 mm at 300 m/s is 0.6096 ms.

    The printed barrel time corresponds to a mean-velocity argument with v = 308.47 m/s, not
    the stated 300 m/s (erratum).
    """
    thesis_barrel_time = 0.00059285
    length = 91.44e-3
    np.testing.assert_allclose(barrel_time(length, 300.0), 0.6096e-3, rtol=1e-12)
    assert abs(barrel_time(length, 300.0) - thesis_barrel_time) > 1e-5
    np.testing.assert_allclose(2 * length / thesis_barrel_time, 308.47, rtol=2e-5)


@pytest.mark.parametrize("shape", ANALYTIC_SHAPES)
def test_barrel_time_holds_for_every_symmetric_pulse(shape):
    """Projectile driven by the pulse from rest covers L in 2 L / v: x(T) = int (T-t) F dt / m."""
    m, v, length = 0.0039, 300.0, 91.44e-3
    duration = barrel_time(length, v)
    p = pulse(shape, impulse=m * v, duration=duration)
    travel = quad(lambda t: (duration - t) * p.force(t), 0, duration, epsabs=0,
                  epsrel=1e-13)[0] / m
    np.testing.assert_allclose(travel, length, rtol=1e-10)


@pytest.mark.parametrize("name, impulse, duration", [
    ("thesis-32acp", 1.3, 0.6e-3), ("air-rifle-177", 0.13, 3.7e-3), ("paintball", 0.27, 7e-3)])
def test_preset_impulse_and_duration_are_about_the_targets(name, impulse, duration):
    launcher = preset(name)
    expected = (launcher.projectile_mass * launcher.muzzle_velocity
                + launcher.charge_mass * launcher.gas_velocity)
    np.testing.assert_allclose(launcher.impulse, expected, rtol=1e-15)
    np.testing.assert_allclose(launcher.impulse, impulse, rtol=0.05)
    np.testing.assert_allclose(launcher.pulse_duration, duration, rtol=0.05)
    p = launcher.pulse()
    assert p.shape == launcher.shape
    np.testing.assert_allclose(p.impulse_between(0, p.duration), launcher.impulse, rtol=1e-14)
    assert p.duration == launcher.pulse_duration


def test_thesis_preset_primary_quantities():
    launcher = preset("thesis-32acp")
    np.testing.assert_allclose(launcher.projectile_mass, 3.888e-3, rtol=1e-4)  # 60 gr
    np.testing.assert_allclose(launcher.gas_velocity, 1219.2, rtol=1e-15)  # 4000 ft/s
    np.testing.assert_allclose(launcher.projectile_mass * launcher.muzzle_velocity, 1.166,
                               rtol=1e-3)
    np.testing.assert_allclose(launcher.charge_mass * launcher.gas_velocity, 0.158, rtol=5e-3)
    assert launcher.pulse_duration == 0.59285e-3  # thesis barrel time, §2.6
    np.testing.assert_allclose(launcher.barrel_time, 0.6096e-3, rtol=1e-12)
    assert (launcher.barrel_length, launcher.mass, launcher.muzzle_velocity) == (0.09144, 0.68,
                                                                                 300.0)
    assert launcher.dispersion_deg == 1.5
    assert launcher.shape == "parabola"


@pytest.mark.parametrize("name", ["air-rifle-177", "paintball"])
def test_pneumatic_presets_pulse_lasts_the_barrel_time(name):
    launcher = preset(name)
    np.testing.assert_allclose(launcher.pulse_duration,
                               2 * launcher.barrel_length / launcher.muzzle_velocity, rtol=1e-15)
    assert launcher.charge_mass == 0.0


@pytest.mark.parametrize("name", PRESETS)
def test_preset_sources_cite_their_numbers(name):
    launcher = PRESETS[name]
    assert launcher.name == name
    for number, unit in ((launcher.muzzle_velocity, "m/s"), (launcher.mass, "kg"),
                         (launcher.dispersion_deg, "deg")):
        assert re.search(rf"(?<![\d.]){number:g}(\.0)? {unit}", launcher.source), number


def test_presets_are_read_only_and_unknown_name_lists_valid_ones():
    with pytest.raises(TypeError):
        PRESETS["new"] = PRESETS["paintball"]
    with pytest.raises(RecoilError) as info:
        preset("bazooka")
    assert "'bazooka'" in str(info.value)
    for name in PRESETS:
        assert name in str(info.value)


@pytest.mark.parametrize("change, message", [
    ({"mass": 0.0}, "mass: must be > 0 kg"),
    ({"projectile_mass": -1e-3}, "projectile_mass: must be > 0 kg"),
    ({"charge_mass": -1e-4}, "charge_mass: must be >= 0 kg"),
    ({"pulse_duration": float("nan")}, "pulse_duration: must be finite"),
    ({"dispersion_deg": -1.0}, "dispersion_deg: must be >= 0 deg"),
    ({"shape": "table"}, "shape: must be one of"),
    ({"name": ""}, "name: must be a non-empty string"),
])
def test_launcher_rejects_bad_fields(change, message):
    with pytest.raises(RecoilError, match=message):
        dataclasses.replace(PRESETS["paintball"], **change)


def test_launcher_requires_its_primary_quantities():
    with pytest.raises(TypeError):
        Launcher(name="x", projectile_mass=1e-3, muzzle_velocity=100.0)


@pytest.mark.parametrize("call, message", [
    (lambda: barrel_time(0.0, 300.0), "barrel_length: must be > 0 m"),
    (lambda: time_of_flight(18.0, 0.0), "velocity: must be > 0 m/s"),
    (lambda: free_recoil_momentum(1e-3, 300.0, -1.0, 10.0), "charge_mass: must be >= 0 kg"),
    (lambda: trunnion_force(1e-3, 300.0, 0.0, 0.0, 1.0, 0.0), "recoil_length: must be > 0 m"),
])
def test_helpers_reject_bad_input(call, message):
    with pytest.raises(RecoilError, match=message):
        call()


def test_grain_constant():
    np.testing.assert_allclose(7000 * GRAIN, POUND, rtol=1e-15)
