"""Recoil pulses: exact impulse of analytic shapes and measured tables, CasADi twin, bad input."""

import io
import math
from pathlib import Path

import casadi as ca
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import quad

from recoilctl.ocp.recoil.pulse import (ANALYTIC_SHAPES, Pulse, RecoilError, pulse,
                                        pulse_from_samples, pulse_from_table)

DATA = Path(__file__).parent / "data"
FORCE_CSV = DATA / "force_time.csv"
PRESSURE_CSV = DATA / "pressure_time.csv"
BORE_32 = math.pi / 4 * 7.65e-3**2  # .32 ACP bore [m^2]


def _quad(p: Pulse, a: float, b: float) -> float:
    """Adaptive quadrature of ``p.force`` over [a, b], split at the pulse's kinks."""
    lo, hi = min(a, b), max(a, b)
    cuts = [lo, *[t for t in p.breakpoints() if lo < t < hi], hi]
    total = sum(quad(p.force, c0, c1, epsabs=0, epsrel=1e-13, limit=200)[0]
                for c0, c1 in zip(cuts[:-1], cuts[1:]))
    return total if b >= a else -total


def _csv_samples(path: Path) -> tuple[np.ndarray, np.ndarray]:
    data = np.loadtxt(path, delimiter=",", comments="#", skiprows=2)
    return data[:, 0], data[:, 1]


PULSES = {
    **{shape: pulse(shape, impulse=1.3249, duration=0.59285e-3) for shape in ANALYTIC_SHAPES},
    "force-table": pulse_from_table(FORCE_CSV),
    "pressure-table": pulse_from_table(PRESSURE_CSV, kind="pressure", bore_area=BORE_32),
}


@pytest.mark.parametrize("shape", ANALYTIC_SHAPES)
@pytest.mark.parametrize("impulse, duration", [(1.3249, 0.59285e-3), (0.132, 3.75e-3), (7.0, 2.0)])
def test_analytic_shape_integrates_to_its_impulse(shape, impulse, duration):
    p = pulse(shape, impulse=impulse, duration=duration)
    np.testing.assert_allclose(quad(p.force, 0, duration, epsabs=0, epsrel=1e-13)[0], impulse,
                               rtol=1e-10)
    np.testing.assert_allclose(p.impulse_between(0, duration), impulse, rtol=1e-14)
    np.testing.assert_allclose(p.impulse_between(-1.0, duration + 1.0), impulse, rtol=1e-14)


@pytest.mark.parametrize("shape, ratio", [("parabola", 2 / 3), ("half-sine", 2 / math.pi),
                                          ("rectangle", 1.0)])
def test_impulse_is_peak_times_duration_times_shape_factor(shape, ratio):
    p = pulse(shape, impulse=2.5, duration=0.004)
    np.testing.assert_allclose(p.impulse, ratio * p.peak * p.duration, rtol=1e-14)
    grid = np.linspace(0, p.duration, 20001)  # includes T/2, where every shape peaks
    np.testing.assert_allclose(np.max(p.force(grid)), p.peak, rtol=1e-12)


def test_parabola_matches_thesis_formula():
    p = pulse("parabola", impulse=1.3249, duration=0.6e-3)
    t = np.linspace(0, p.duration, 7)
    T = p.duration
    np.testing.assert_allclose(p.force(t), p.peak * 4 * t * (T - t) / T**2, rtol=1e-13,
                               atol=1e-12)


@pytest.mark.parametrize("name", PULSES)
def test_force_is_zero_outside_the_pulse_and_keeps_shape(name):
    p = PULSES[name]
    t = np.array([[-1e-3, -1e-12], [p.duration * (1 + 1e-9), 10.0]])
    assert p.force(t).shape == (2, 2)
    np.testing.assert_array_equal(p.force(t), 0.0)
    assert isinstance(p.force(0.5 * p.duration), float)
    assert p.force(0.5 * p.duration) > 0


@pytest.mark.parametrize("name", PULSES)
@settings(max_examples=30, deadline=None)
@given(a=st.floats(-0.5, 1.5), b=st.floats(-0.5, 1.5))
def test_impulse_between_equals_quadrature(name, a, b):
    p = PULSES[name]
    a, b = a * p.duration, b * p.duration
    np.testing.assert_allclose(p.impulse_between(a, b), _quad(p, a, b), rtol=1e-10,
                               atol=1e-13 * p.impulse)


@pytest.mark.parametrize("name", PULSES)
def test_impulse_between_is_vectorised_and_additive(name):
    p = PULSES[name]
    edges = np.linspace(-0.1, 1.1, 38) * p.duration
    pieces = p.impulse_between(edges[:-1], edges[1:])
    assert pieces.shape == (37,)
    np.testing.assert_allclose(pieces.sum(), p.impulse, rtol=1e-12)
    np.testing.assert_allclose(p.impulse_between(edges[-1], edges[0]), -p.impulse, rtol=1e-12)


def test_breakpoints():
    p = PULSES["rectangle"]
    np.testing.assert_array_equal(p.breakpoints(), [0.0, p.duration])
    table = PULSES["force-table"]
    np.testing.assert_array_equal(table.breakpoints(), _csv_samples(FORCE_CSV)[0])


def test_force_table_is_its_csv_and_integrates_to_the_trapezoid_sum():
    t, f = _csv_samples(FORCE_CSV)
    p = PULSES["force-table"]
    assert p.shape == "table"
    np.testing.assert_array_equal(p.times, t)
    np.testing.assert_array_equal(p.forces, f)
    assert p.duration == t[-1]
    assert p.peak == f.max()
    np.testing.assert_allclose(p.impulse, np.trapezoid(f, t), rtol=1e-14)
    np.testing.assert_allclose(p.force(t), f, rtol=1e-15)


def test_pressure_table_is_pressure_times_bore_area():
    t, pressure = _csv_samples(PRESSURE_CSV)
    p = PULSES["pressure-table"]
    np.testing.assert_allclose(p.forces, pressure * BORE_32, rtol=1e-15)
    np.testing.assert_allclose(p.impulse, np.trapezoid(pressure * BORE_32, t), rtol=1e-14)


@pytest.mark.parametrize("kwargs, path", [({}, FORCE_CSV),
                                          ({"kind": "pressure", "bore_area": BORE_32},
                                           PRESSURE_CSV)])
def test_table_rescales_to_the_requested_impulse_exactly(kwargs, path):
    raw = pulse_from_table(path, **kwargs)
    p = pulse_from_table(path, impulse=1.3249, **kwargs)
    assert p.impulse == 1.3249
    np.testing.assert_allclose(np.trapezoid(p.forces, p.times), 1.3249, rtol=1e-14)
    np.testing.assert_allclose(p.impulse_between(0, p.duration), 1.3249, rtol=1e-14)
    np.testing.assert_allclose(np.array(p.forces) / raw.forces[3], np.array(raw.forces)
                               / raw.forces[3] * 1.3249 / raw.impulse, rtol=1e-14)


def test_table_times_are_shifted_to_zero_and_header_units_converted():
    si = pulse_from_table(io.StringIO("time_s,force_N\n0.010,0\n0.011,200\n0.013,0\n"))
    np.testing.assert_allclose(si.times, [0.0, 0.001, 0.003], atol=1e-15)
    assert si.duration == si.times[-1]
    other = pulse_from_table(io.StringIO("force [kN], time [ms]\n0, 10\n0.2, 11\n0, 13\n"))
    np.testing.assert_allclose(other.times, si.times, atol=1e-15)
    np.testing.assert_allclose(other.forces, si.forces, rtol=1e-15)
    psi = pulse_from_table(io.StringIO("time_us,pressure_psi\n0,0\n1000,1\n3000,0\n"),
                           kind="pressure", bore_area=0.0254**2)
    np.testing.assert_allclose(psi.peak, 4.4482216152605, rtol=1e-13)  # 1 psi on 1 in^2 = 1 lbf


def test_headerless_table_and_samples_constructor_agree():
    p = pulse_from_table(io.StringIO("0,0\n1e-4,10\n3e-4,0\n"))
    q = pulse_from_samples([0, 1e-4, 3e-4], [0, 10, 0])
    assert p == q
    np.testing.assert_allclose(p.impulse, 0.5 * 10 * 3e-4, rtol=1e-14)


@pytest.mark.parametrize("text, kwargs, message", [
    ("time_s,force_N\n0,0\n0.002,5\n0.001,0\n", {}, ":4: time must be strictly increasing"),
    ("time_s,force_N\n0,0\n0.001,5\n0.001,0\n", {}, ":4: time must be strictly increasing"),
    ("time_s,force_N\n0,0\n0.001,-1e-9\n0.002,0\n", {}, ":3: force must be >= 0"),
    ("time_s\n0\n0.001\n", {}, ":1: missing column 'force'"),
    ("time_s,pressure_Pa\n0,0\n0.001,5\n", {}, ":1: missing column 'force'"),
    ("0,0\n0.001\n0.002,0\n", {}, ":2: expected 2 columns"),
    ("time_s,force_N\n0,0\n0.001,abc\n", {}, ":3: not a number"),
    ("time_s,force_N\n0,0\n0.001,nan\n", {}, ":3: values must be finite"),
    ("time_ms,force_lbf\n0,0\n1,5\n", {}, ":1: column 'force_lbf' has unknown unit"),
    ("time_s,pressure_Pa\n0,0\n0.001,5\n", {"kind": "pressure"}, "bore_area [m^2] is required"),
    ("time_s,force_N\n0,0\n0.001,5\n", {"bore_area": 1e-4}, "bore_area applies only"),
    ("time_s,force_N\n0,0\n0.001,0\n", {}, "impulse: must be > 0"),
    ("time_s,force_N\n0,0\n0.001,0\n", {"impulse": 1.0}, "cannot rescale"),
    ("time_s,force_N\n0,0\n0.001,3\n", {"impulse": -1.0}, "impulse: must be > 0"),
    ("", {}, "needs at least 2 data rows (got 0)"),
    ("time_s,force_N\n\n# only a comment\n0,1\n", {}, "needs at least 2 data rows (got 1)"),
])
def test_malformed_table_names_file_and_line(tmp_path, text, kwargs, message):
    path = tmp_path / "bad_recoil.csv"
    path.write_text(text)
    with pytest.raises(RecoilError) as info:
        pulse_from_table(path, **kwargs)
    assert str(path) in str(info.value)
    assert message in str(info.value)
    assert "\n" not in str(info.value)


def test_missing_file_and_unknown_kind_raise():
    with pytest.raises(RecoilError, match="no_such_file.csv: cannot read"):
        pulse_from_table(DATA / "no_such_file.csv")
    with pytest.raises(RecoilError, match="force_time.csv: kind must be"):
        pulse_from_table(FORCE_CSV, kind="torque")


@pytest.mark.parametrize("kwargs, message", [
    ({"shape": "triangle", "impulse": 1.0, "duration": 1.0}, "shape: must be one of"),
    ({"shape": "table", "impulse": 1.0, "duration": 1.0}, "use pulse_from_table"),
    ({"shape": "parabola", "impulse": 0.0, "duration": 1.0}, "impulse: must be > 0 N*s"),
    ({"shape": "parabola", "impulse": 1.0, "duration": -1e-3}, "duration: must be > 0 s"),
    ({"shape": "parabola", "impulse": math.inf, "duration": 1.0}, "impulse: must be finite"),
    ({"shape": "parabola", "impulse": 1.0, "duration": math.nan}, "duration: must be finite"),
    ({"shape": "parabola", "impulse": "1", "duration": 1.0}, "impulse: must be a number"),
])
def test_bad_analytic_pulse_raises(kwargs, message):
    shape = kwargs.pop("shape")
    with pytest.raises(RecoilError) as info:
        pulse(shape, **kwargs)
    assert message in str(info.value)


@pytest.mark.parametrize("kwargs, message", [
    ({"shape": "rectangle", "times": (0.0, 1.0), "forces": (1.0, 1.0)}, "only a 'table'"),
    ({"shape": "table", "times": (0.0, 1.0), "forces": (1.0, 1.0), "impulse": 2.0},
     "differs from the table's trapezoid integral"),
    ({"shape": "table", "times": (0.0, 0.5), "forces": (1.0, 1.0)}, "must run from 0"),
    ({"shape": "table", "times": (0.0, 1.0, 1.0), "forces": (1.0, 1.0, 1.0)},
     "strictly increasing"),
    ({"shape": "table", "times": (0.0,), "forces": (1.0,)}, "at least 2"),
])
def test_inconsistent_pulse_value_raises(kwargs, message):
    fields = {"impulse": 1.0, "duration": 1.0, **kwargs}
    with pytest.raises(RecoilError, match=message):
        Pulse(**fields)


@pytest.mark.parametrize("name", PULSES)
@pytest.mark.parametrize("sym", [ca.SX, ca.MX])
def test_casadi_force_agrees_with_force(name, sym):
    p = PULSES[name]
    t = sym.sym("t")
    f = ca.Function("f", [t], [p.casadi_force(t)])
    grid = np.concatenate([np.linspace(-0.2, 1.2, 141) * p.duration, p.breakpoints()])
    values = np.array([float(f(x)) for x in grid])
    np.testing.assert_allclose(values, p.force(grid), rtol=1e-12, atol=1e-12 * p.peak)
    np.testing.assert_allclose(p.casadi_force(grid).full().ravel(), p.force(grid), rtol=1e-12,
                               atol=1e-12 * p.peak)


def test_casadi_force_derivative_matches_closed_form():
    p = PULSES["parabola"]
    t = ca.SX.sym("t")
    dfdt = ca.Function("dfdt", [t], [ca.jacobian(p.casadi_force(t), t)])
    T = p.duration
    for x in (0.1 * T, 0.5 * T, 0.8 * T):
        np.testing.assert_allclose(float(dfdt(x)), p.peak * 4 * (T - 2 * x) / T**2,
                                   rtol=1e-12, atol=1e-9 * p.peak / T)
    assert float(dfdt(1.5 * T)) == 0.0
