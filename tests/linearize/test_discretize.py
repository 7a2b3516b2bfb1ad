"""Zero-order-hold sampling against closed forms and a second method (Van Loan's exponential)."""

import control
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.linalg import expm

from recoilctl.linearize.discretize import discretize
from recoilctl.linearize.linear_model import LinearModel, linearize
from recoilctl.ocp.plants import planar3dof
from recoilctl.ocp.plants.signals import Signal, names
from recoilctl.ocp.plants.trim import OperatingPoint, operating_point

PLANAR = planar3dof.build()
PLANAR_LIN = linearize(PLANAR, operating_point(PLANAR))


def _linear(a, b, e) -> LinearModel:
    n, m, k = len(a), np.shape(b)[1], np.shape(e)[1]
    states = tuple(Signal(f"s{i}", "1", "state") for i in range(n))
    inputs = tuple(Signal(f"u{i}", "1", "input") for i in range(m))
    dist = tuple(Signal(f"d{i}", "1", "disturbance") for i in range(k))
    op = OperatingPoint(model="test", states=states, controls=inputs, x=np.zeros(n),
                        u=np.zeros(m), residual=0.0)
    return LinearModel(A=np.asarray(a, float), B=np.asarray(b, float), E=np.asarray(e, float),
                       C=np.eye(n), D=np.zeros((n, m)), states=states, inputs=inputs,
                       disturbances=dist, outputs=states, operating_point=op, plant="test")


@given(dt=st.floats(1e-4, 2.0))
@settings(max_examples=30, deadline=None)
def test_double_integrator_matches_the_closed_form(dt):
    lin = _linear([[0.0, 1.0], [0.0, 0.0]], [[0.0], [1.0]], [[0.0], [2.0]])
    disc = discretize(lin, dt)
    np.testing.assert_allclose(disc.Ad, [[1.0, dt], [0.0, 1.0]], rtol=0, atol=1e-12)
    np.testing.assert_allclose(disc.Bd, [[dt ** 2 / 2], [dt]], rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(disc.Ed, [[dt ** 2], [2 * dt]], rtol=1e-12, atol=1e-15)
    assert disc.dt == dt


@pytest.mark.parametrize("tau, dt", [(0.02, 0.004), (0.02, 0.1), (1.0, 1e-3)])
def test_first_order_lag_matches_the_closed_form(tau, dt):
    """x' = (u - x)/tau held over dt: x+ = e^(-dt/tau) x + (1 - e^(-dt/tau)) u."""
    disc = discretize(_linear([[-1.0 / tau]], [[1.0 / tau]], [[0.0]]), dt)
    decay = np.exp(-dt / tau)
    np.testing.assert_allclose(disc.Ad, [[decay]], rtol=1e-13)
    np.testing.assert_allclose(disc.Bd, [[1.0 - decay]], rtol=1e-12)
    np.testing.assert_allclose(disc.Ed, [[0.0]], atol=0)


def test_planar3dof_matches_van_loans_block_exponential_and_python_control():
    dt = 1.0 / 250.0
    lin = PLANAR_LIN
    disc = discretize(lin, dt)
    n, m, k = lin.A.shape[0], lin.B.shape[1], lin.E.shape[1]
    block = np.zeros((n + m + k, n + m + k))
    block[:n, :n], block[:n, n:n + m], block[:n, n + m:] = lin.A, lin.B, lin.E
    big = expm(block * dt)
    np.testing.assert_allclose(disc.Ad, big[:n, :n], rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(disc.Bd, big[:n, n:n + m], rtol=1e-10, atol=1e-14)
    np.testing.assert_allclose(disc.Ed, big[:n, n + m:], rtol=1e-10, atol=1e-14)
    ref = control.c2d(control.ss(lin.A, lin.B, lin.C, lin.D), dt, "zoh")
    np.testing.assert_allclose(disc.Bd, ref.B, rtol=1e-10, atol=1e-14)
    np.testing.assert_allclose(np.abs(disc.poles()), np.abs(np.exp(lin.poles() * dt)),
                               rtol=1e-12)


def test_names_output_map_and_source_are_kept():
    disc = discretize(PLANAR_LIN, 0.01)
    assert disc.source is PLANAR_LIN
    assert names(disc.states) == names(PLANAR.states)
    assert names(disc.inputs) == ("F1", "F2") and names(disc.disturbances) == ("F3", "F4", "tau")
    np.testing.assert_array_equal(disc.C, PLANAR_LIN.C)
    np.testing.assert_array_equal(disc.D, PLANAR_LIN.D)
    sys = disc.to_statespace()
    assert sys.dt == 0.01 and sys.input_labels == ["F1", "F2"]


@pytest.mark.parametrize("dt", [0.0, -1e-3, float("nan"), float("inf")])
def test_rejects_a_bad_sample_period(dt):
    with pytest.raises(ValueError, match="dt must be a positive"):
        discretize(PLANAR_LIN, dt)
