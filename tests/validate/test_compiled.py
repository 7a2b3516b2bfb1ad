"""The compiled functions against CasADi's own evaluation of the same function."""

import casadi as ca
import numpy as np
import pytest

from recoilctl.validate.compiled_plant import CompiledFunction, compiler


def _function() -> ca.Function:
    x, z = ca.SX.sym("x", 3, 2), ca.SX.sym("z", 2)
    return ca.Function("rc_test_pair", [x, z], [ca.sin(x) @ z, ca.vertcat(z[0] * z[1], x[2, 1])])


@pytest.mark.skipif(compiler() is None, reason="needs a C compiler")
def test_the_compiled_function_returns_casadis_values_in_new_arrays():
    fn = _function()
    compiled, interpreted = CompiledFunction(fn), CompiledFunction(fn, use_compiler=False)
    assert compiled.compiled and not interpreted.compiled
    rng = np.random.default_rng(3)
    x, z = rng.standard_normal((2, 3)), rng.standard_normal(2)  # x: (cols, rows)
    first = compiled(x, z)
    expected = [np.asarray(v).T for v in fn(x.T, z)]
    for got, want, shape in zip(first, expected, ((1, 3), (1, 2))):
        assert got.shape == shape
        np.testing.assert_allclose(got, want.reshape(shape), rtol=1e-15, atol=1e-15)
    for got, want in zip(interpreted(x, z), first):
        np.testing.assert_allclose(got, want, rtol=1e-15, atol=1e-15)
    # A later call must not overwrite what an earlier one returned, and a list is an input.
    kept = [a.copy() for a in first]
    second = compiled(np.zeros((2, 3)), [1.0, 2.0])
    for a, b in zip(first, kept):
        np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(second[1], [[2.0, 0.0]])


@pytest.mark.skipif(compiler() is None, reason="needs a C compiler")
def test_an_input_of_the_wrong_size_is_refused():
    with pytest.raises(ValueError, match="input 1 has 3 values, expected 2"):
        CompiledFunction(_function())(np.zeros(6), np.zeros(3))
