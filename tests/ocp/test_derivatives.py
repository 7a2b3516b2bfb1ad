"""The OCP's derivatives assembled from one step's (``ocp/limit/derivatives.py``) against CasADi's
own, derived from the whole problem expanded to scalars: the same constraint Jacobian and
Lagrangian Hessian, pattern and values, in the scaled space IPOPT sees; and a step's
derivatives compiled (``recoilctl/base/native.py``) equal to the virtual machine's, bit for bit."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from recoilctl.ocp.plants import planar3dof
from recoilctl.ocp.limit.derivatives import nlp_derivatives
from recoilctl.ocp.recoil.launcher import preset
from recoilctl.ocp.recoil.mount import recoil_input
from recoilctl.base.native import compiler, native
from recoilctl.ocp.limit.transcription import (TranscriptionSettings, multiple_shooting,
                                               shooting_grid, step_function)
from recoilctl.ocp.plants.trim import operating_point


def _problem() -> tuple[ca.Opti, object]:
    """A short burst on the planar plant: pulse and pulse-free steps, a command held over
    several intervals, nonlinear constraints beside the continuity, scaled commands."""
    model = planar3dof.build()
    op = operating_point(model)
    pulse = preset("thesis-32acp").pulse()
    grid = shooting_grid(0.0, 0.03, rate_hz=250.0, fired=(0.0105,), pulse=pulse,
                         extra=np.arange(0.0, 0.03, 1e-3))
    opti = ca.Opti()
    sh = multiple_shooting(opti, model, grid, x0=op.x, pulse=pulse,
                           recoil_input=recoil_input(model, offset=0.05))
    theta = model.state_index("theta")
    r = opti.variable()
    opti.subject_to(ca.sin(sh.X[theta, :]) ** 2 <= 0.1)
    opti.subject_to(ca.sum1(sh.X[:2, :] ** 2) <= r ** 2)
    opti.minimize(r + ca.sumsqr(sh.U[:, 1:] * sh.U[:, :-1]) * 1e-9 + sh.X[theta, -1] ** 4)
    return opti, sh


def test_the_assembled_derivatives_are_casadis_own():
    opti, sh = _problem()
    mine = nlp_derivatives(opti, sh)
    settings = TranscriptionSettings(max_iter=0)
    opti.solver("ipopt", settings.ipopt_options())
    try:
        opti.solve()
    except RuntimeError:
        pass  # zero iterations: only the solver's functions are wanted
    reference = opti.debug.casadi_solver
    rng = np.random.default_rng(1)
    n, m = reference.size1_in("x0"), reference.size1_in("lbg")
    assert n > 100 and m > 100
    for _ in range(3):
        x = rng.normal(size=n)
        lam_f, lam_g = rng.normal(), rng.normal(size=m)
        g_ref, jac_ref = reference.get_function("nlp_jac_g")(x, [])
        g, jac = mine["jac_g"](x, [])
        np.testing.assert_allclose(np.asarray(g), np.asarray(g_ref), rtol=1e-12, atol=1e-12)
        assert jac.sparsity() == jac_ref.sparsity()
        np.testing.assert_allclose(jac.nonzeros(), jac_ref.nonzeros(), rtol=1e-10,
                                   atol=1e-12)
        hess_ref = reference.get_function("nlp_hess_l")(x, [], lam_f, lam_g)
        hess = mine["hess_lag"](x, [], lam_f, lam_g)
        assert hess.sparsity().is_triu()
        np.testing.assert_allclose(np.asarray(ca.densify(hess)),
                                   np.asarray(ca.densify(hess_ref)), rtol=1e-9,
                                   atol=1e-9 * float(ca.norm_inf(hess_ref)))
        assert float(ca.norm_inf(hess_ref)) > 0


@pytest.mark.skipif(compiler() is None, reason="needs a C compiler")
def test_the_compiled_step_derivatives_are_the_virtual_machines_to_the_last_bit():
    model = planar3dof.build()
    step = step_function(model, pulse=preset("thesis-32acp").pulse(),
                         recoil_input=recoil_input(model, offset=0.05))
    x, u, seg = (ca.SX.sym(n, step.size1_in(i)) for i, n in enumerate(("x", "u", "seg")))
    f = step(x, u, seg)
    jac = ca.Function("step_jac", [x, u, seg], [ca.jacobian(f, ca.vertcat(x, u))])
    compiled = native(jac)
    assert compiled.is_a("External")
    rng = np.random.default_rng(2)
    for _ in range(5):
        args = (rng.normal(size=model.nx), 300 + 50 * rng.normal(size=model.nu),
                [0.01, 1e-4 * rng.uniform(0.5, 1.5), 0.0099, 1.0])
        np.testing.assert_array_equal(np.asarray(compiled(*args)), np.asarray(jac(*args)))
