"""Pole placement: achieved poles (continuous and sampled), a scalar closed form, rejections."""

import json
import warnings
from dataclasses import dataclass

import casadi as ca
import control
import numpy as np
import pytest

from recoilctl.design.controller import ControllerError
from recoilctl.design.laws.place import place
from recoilctl.linearize.discretize import discretize
from recoilctl.linearize.linear_model import linearize
from recoilctl.ocp.plants import planar3dof, quad3d
from recoilctl.ocp.plants.model import PlantModel, assemble, parameter_symbols
from recoilctl.ocp.plants.params import param
from recoilctl.ocp.plants.signals import Signal
from recoilctl.ocp.plants.trim import operating_point

RATE_HZ = 250.0
PLANAR = planar3dof.build()
PLANAR_OP = operating_point(PLANAR)
PLANAR_LIN = linearize(PLANAR, PLANAR_OP)
# Pitch ~8 rad/s, position ~1.5 rad/s and height ~3 rad/s (as the study's PID), motors kept fast.
POLES = np.array([-6.4 + 4.8j, -6.4 - 4.8j, -1.2 + 0.9j, -1.2 - 0.9j, -2.4, -3.6, -40.0, -45.0])


@dataclass(frozen=True)
class ScalarParams:
    a: float = param(0.5, "1/s", "open-loop pole", strict=False)
    b: float = param(2.0, "m/(N*s)", "input gain", strict=False)


def scalar_plant(a: float, b: float) -> PlantModel:
    """x' = a x + b u + d, y = x."""
    params = ScalarParams(a=a, b=b)
    p, s = parameter_symbols(params)
    x, u, d = ca.SX.sym("x", 1), ca.SX.sym("u", 1), ca.SX.sym("d", 1)
    return assemble("scalar", params, states=(Signal("x", "m", "position"),),
                    controls=(Signal("u", "N", "input"),),
                    disturbances=(Signal("d", "m/s", "disturbance rate"),),
                    outputs=(Signal("x", "m", "position"),), x=x, u=u, d=d, p=p,
                    xdot=s["a"] * x + s["b"] * u + d, y=x, u_min=np.array([-1e3]),
                    u_max=np.array([1e3]), u_nominal=np.array([0.0]))


def _sorted(p):
    p = np.asarray(p, dtype=complex)
    return p[np.lexsort((p.imag, p.real))]


def _complex(data):
    return np.array(data["real"]) + 1j * np.array(data["imag"])


def test_continuous_placement_achieves_its_poles_through_the_law():
    ctrl = place(PLANAR, PLANAR_OP, poles=POLES, rate_hz=RATE_HZ, discrete=False)
    achieved = np.linalg.eigvals(PLANAR_LIN.A - PLANAR_LIN.B @ ctrl.K)
    np.testing.assert_allclose(_sorted(achieved), _sorted(POLES), rtol=1e-8)
    closed = linearize(PLANAR, PLANAR_OP, controller=ctrl)
    np.testing.assert_allclose(closed.poles(), _sorted(POLES), rtol=1e-8)
    np.testing.assert_allclose(_complex(ctrl.extra["closed_loop_poles"]), _sorted(POLES),
                               rtol=1e-8)


def test_discrete_placement_achieves_the_mapped_poles():
    ctrl = place(PLANAR, PLANAR_OP, poles=POLES, rate_hz=RATE_HZ)
    disc = discretize(PLANAR_LIN, 1.0 / RATE_HZ)
    target = _sorted(np.exp(POLES / RATE_HZ))
    np.testing.assert_allclose(_sorted(np.linalg.eigvals(disc.Ad - disc.Bd @ ctrl.K)), target,
                               rtol=1e-8)
    np.testing.assert_allclose(_complex(ctrl.extra["target_poles"]), target, rtol=1e-12)
    np.testing.assert_allclose(_complex(ctrl.extra["poles"]), _sorted(POLES), rtol=0)


def test_sensitivity_measures_are_reported():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        ctrl = place(PLANAR, PLANAR_OP, poles=POLES, rate_hz=RATE_HZ)
        # Clustering the poles makes the eigenvectors nearly parallel: a worse-conditioned gain.
        clustered = place(PLANAR, PLANAR_OP, poles=[-3.0, -3.01, -3.02, -3.03, -3.04, -3.05,
                                                    -40.0, -45.0], rate_hz=RATE_HZ)
    table = ctrl.gain_table()
    assert table.kind == "place" and ctrl.kind == "place"
    np.testing.assert_allclose(table.extra["gain_norm"], np.linalg.norm(ctrl.K, 2), rtol=1e-12)
    assert table.extra["eigenvector_condition"] >= 1.0 and table.extra["pole_error"] < 1e-8
    assert table.extra["robustness_converged"] is True and table.extra["notes"] == []
    assert len(table.gains) == 2 * 8
    json.dumps(table.as_dict(), allow_nan=False)
    assert clustered.extra["eigenvector_condition"] > table.extra["eigenvector_condition"]
    # Bauer-Fike: round-off in the loop moves the poles by about eps * kappa(V).
    assert clustered.extra["pole_error"] < 1e3 * np.finfo(float).eps * clustered.extra[
        "eigenvector_condition"]


QUAD = quad3d.build(quad3d.Quad3dParams())
QUAD_OP = operating_point(QUAD)
# Motors fast, the rest spread over 2-8 rad/s: scipy's conditioning iteration stops at maxiter.
QUAD_POLES = np.concatenate([[-40.0, -41.0, -42.0, -43.0], np.linspace(-2.0, -8.0, 12)])


def test_unconverged_conditioning_iteration_is_a_note_not_a_warning():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        ctrl = place(QUAD, QUAD_OP, poles=QUAD_POLES, rate_hz=RATE_HZ)
    # Independently of the gain table: the sampled loop's eigenvalues are e^(p T).
    disc = discretize(linearize(QUAD, QUAD_OP), 1.0 / RATE_HZ)
    np.testing.assert_allclose(_sorted(np.linalg.eigvals(disc.Ad - disc.Bd @ ctrl.K)),
                               _sorted(np.exp(QUAD_POLES / RATE_HZ)), rtol=1e-8)
    extra = ctrl.gain_table().extra
    assert extra["robustness_converged"] is False
    (note,) = extra["notes"]
    assert note.startswith("placement achieved (largest relative pole error ")
    assert f"did not converge, kappa_2(V) = {extra['eigenvector_condition']:.2g}" in note
    assert {"pole_error", "eigenvector_condition", "gain_norm", "closed_loop_poles",
            "target_poles", "poles", "discrete", "saturate"} <= set(extra)
    json.dumps(ctrl.gain_table().as_dict(), allow_nan=False)


def test_other_warnings_of_the_library_become_notes(monkeypatch):
    def noisy_place(a, b, p):
        warnings.warn("something odd", RuntimeWarning)
        return np.zeros((b.shape[1], a.shape[0]))

    monkeypatch.setattr(control, "place", noisy_place)
    model = scalar_plant(-1.0, 1.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        ctrl = place(model, operating_point(model), poles=[-1.0], rate_hz=RATE_HZ,
                     discrete=False)
    assert ctrl.extra["notes"] == ["control.place warned (RuntimeWarning): something odd"]
    assert ctrl.extra["robustness_converged"] is True


@pytest.mark.parametrize("a, b, pole", [(0.5, 2.0, -3.0), (-1.0, 0.5, -0.2), (2.0, -1.0, -4.0)])
def test_scalar_placement_matches_the_closed_form(a, b, pole):
    """a - b K = p gives K = (a - p) / b; sampled, ad - bd K = e^(p T)."""
    model = scalar_plant(a, b)
    op = operating_point(model)
    cont = place(model, op, poles=[pole], rate_hz=RATE_HZ, discrete=False)
    np.testing.assert_allclose(cont.K, [[(a - pole) / b]], rtol=1e-12)
    disc = place(model, op, poles=[pole], rate_hz=RATE_HZ)
    dt = 1.0 / RATE_HZ
    bd = b * np.expm1(a * dt) / a
    np.testing.assert_allclose(disc.K, [[(np.exp(a * dt) - np.exp(pole * dt)) / bd]],
                               rtol=1e-10)
    assert disc.extra["eigenvector_condition"] == pytest.approx(1.0)


@pytest.mark.parametrize("poles, match", [
    (POLES[:-1], "8 poles are needed"),
    (np.append(POLES, -50.0), "8 poles are needed"),
    (np.array([-1 + 1j, -1 + 1j, -2, -3, -4, -5, -40, -45]), "conjugate pairs"),
    (np.array([-1 + 1j, -2, -3, -4, -5, -6, -40, -45]), "conjugate pairs"),
    (np.array([-2.0, -2.0, -2.0, -3, -4, -5, -40, -45]), "cannot place"),
    (np.array([-1, -2, -3, -4, -5, -6, -7, np.nan]), "finite"),
    ("fast", "poles must be numbers"),
])
def test_rejects_bad_pole_sets(poles, match):
    with pytest.raises(ControllerError, match=match):
        place(PLANAR, PLANAR_OP, poles=poles, rate_hz=RATE_HZ)


@pytest.mark.parametrize("a", [0.5, -0.5])
@pytest.mark.parametrize("discrete", [True, False])
def test_rejects_an_uncontrollable_pair_even_if_stable(a, discrete):
    model = scalar_plant(a, 0.0)
    with pytest.raises(ControllerError, match="not controllable.*involving x"):
        place(model, operating_point(model), poles=[-2.0], rate_hz=RATE_HZ, discrete=discrete)


def test_rejects_a_bad_rate():
    with pytest.raises(ControllerError, match="rate_hz"):
        place(PLANAR, PLANAR_OP, poles=POLES, rate_hz=-1.0)


def test_a_placement_that_misses_its_poles_is_refused():
    """rig2d at the Bryson LQR's poles damped to 0.7 (the main job's target): scipy returns a
    gain whose closed loop is far from the target (relative error ~80), which must not be
    passed off as a placement."""
    from recoilctl.design.laws.lqr_kind import bryson
    from recoilctl.design.laws.place_kind import damped_poles
    from recoilctl.ocp.plants import rig2d

    model = rig2d.build(rig2d.Rig2dParams())
    op = operating_point(model)
    poles = damped_poles(bryson(model, op, rate_hz=250.0), 250.0)
    with pytest.raises(ControllerError, match="misses the requested poles"):
        place(model, op, poles=poles, rate_hz=250.0)
