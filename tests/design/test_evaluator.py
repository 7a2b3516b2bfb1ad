"""The buffered evaluator against CasADi's own call of the same function."""

import pickle

import casadi as ca
import numpy as np

from recoilctl.design.evaluator import Evaluator


def _function() -> ca.Function:
    """Dense, structurally sparse (a zero entry) and empty outputs, a matrix input."""
    x, m = ca.SX.sym("x", 3), ca.SX.sym("m", 2, 2)
    return ca.Function("f", [x, m], [ca.vertcat(ca.sin(x[0]) * m[1, 0], 0, x[2] * m[0, 1]),
                                     m @ x[:2], ca.SX(0, 1)])


def test_the_evaluator_gives_casadis_values_as_flat_new_arrays():
    fn = _function()
    evaluate = Evaluator(fn)
    rng = np.random.default_rng(5)
    x, m = rng.standard_normal(3), rng.standard_normal((2, 2))
    got = evaluate(x, m.ravel(order="F"))  # column-major entries
    want = [np.asarray(ca.densify(v)).ravel(order="F") for v in fn(x, m)]
    assert [g.shape for g in got] == [(3,), (2,), (0,)]
    for g, w in zip(got, want):
        np.testing.assert_array_equal(g, w)
    kept = [g.copy() for g in got]
    evaluate(np.zeros(3), np.zeros(4))  # a later call leaves what was returned alone
    for g, k in zip(got, kept):
        np.testing.assert_array_equal(g, k)


def test_a_pickled_evaluator_opens_its_own_buffer():
    evaluate = Evaluator(_function())
    copy = pickle.loads(pickle.dumps(evaluate))
    x, m = np.array([0.3, -1.0, 2.0]), np.arange(4.0)
    for g, w in zip(copy(x, m), evaluate(x, m)):
        np.testing.assert_array_equal(g, w)
