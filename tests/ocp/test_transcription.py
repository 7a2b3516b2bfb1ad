"""The multiple-shooting transcription: its continuity constraints hold, to the last bit, on
states stepped forward by the pulse-resolving RK4 step, in the intervals a pulse acts in and in
those it does not (which take the step without the recoil force)."""

from __future__ import annotations

import casadi as ca
import numpy as np

from recoilctl.ocp.plants import planar3dof
from recoilctl.ocp.recoil.launcher import preset
from recoilctl.ocp.recoil.mount import recoil_input
from recoilctl.ocp.limit.transcription import multiple_shooting, shooting_grid, step_function
from recoilctl.ocp.plants.trim import operating_point


def test_the_continuity_constraints_vanish_on_states_stepped_through_the_pulse():
    model = planar3dof.build()
    op = operating_point(model)
    pulse = preset("thesis-32acp").pulse()
    b = recoil_input(model, offset=0.05)
    grid = shooting_grid(0.0, 0.03, rate_hz=250.0, fired=(0.0105,), pulse=pulse,
                         extra=np.arange(0.0, 0.03, 1e-3))
    on = np.isfinite(grid.fired)
    assert 0 < on.sum() < grid.n
    opti = ca.Opti()
    sh = multiple_shooting(opti, model, grid, x0=op.x, pulse=pulse, recoil_input=b)
    # Forward: every interval by the step with the force, commands off trim.
    step = step_function(model, pulse=pulse, recoil_input=b)
    u = np.asarray(op.u)[None, :] * (1.0 + 0.05 * np.sin(np.arange(len(grid.samples))))[:, None]
    x = [np.asarray(op.x, dtype=float)]
    for i in range(grid.n):
        seg = [grid.t[i], grid.t[i + 1] - grid.t[i], grid.fired[i] if on[i] else 0.0,
               float(on[i])]
        x.append(np.asarray(step(x[-1], u[grid.hold[i]], seg)).ravel())
    residual = ca.Function("g", [sh.X, sh.U], [opti.g])(np.array(x).T, u.T)
    # The rows are x0, the continuity (nx per interval), then the command bounds.
    continuity = np.asarray(residual).ravel()[model.nx:model.nx * (grid.n + 1)]
    assert np.abs(np.asarray(x)).max() > 0 and np.ptp(np.asarray(x)[:, 3]) > 0
    np.testing.assert_array_equal(continuity, 0.0)
