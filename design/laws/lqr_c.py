"""C for the sampled state feedback of :mod:`recoilctl.design.laws.lqr` (the ``lqr`` and ``place``
kinds): :math:`u = u^* - K_x (x - x^*) - K_z z`, saturation, and the integrators
:math:`z_{k+1} = z_k + (C_i (x - x^*) + D_i (u_{raw} - u^*)) / f_s` of the integrated outputs.

The integrated outputs must be affine in the state and command (they are states on every
plant here); the generator reads :math:`C_i`, :math:`D_i` from the plant's output map and
refuses a nonlinear one.
"""

from __future__ import annotations

from typing import Any, Mapping

import casadi as ca
import numpy as np

from recoilctl.design.codegen.cwrite import (CodegenError, Emitter, GeneratedCode, check_inputs,
                                             comment_block, feedback_source, header_text, limits)
from recoilctl.design.controller import Controller
from recoilctl.design.laws.lqr import StateFeedback
from recoilctl.ocp.plants.model import PlantModel


def output_rows(model: PlantModel, outputs: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray]:
    """:math:`(C_i, D_i)` of the named outputs of ``model.h``, which must be affine in
    :math:`(x, u)`.

    Raises
    ------
    CodegenError
        For an output that is not affine in the state and command.
    """
    x, u = ca.SX.sym("x", model.nx), ca.SX.sym("u", model.nu)
    y = model.h(x, u, ca.DM.zeros(model.nd), model.p)
    out_names = [s.name for s in model.outputs]
    rows_c, rows_d = [], []
    for name in outputs:
        yi = y[out_names.index(name)]
        jac = ca.jacobian(yi, ca.vertcat(x, u))
        if ca.depends_on(jac, ca.vertcat(x, u)):
            raise CodegenError(f"the integrated output {name} is not affine in the state and "
                               "command; no C generator for its integrator")
        j = np.asarray(ca.evalf(jac), dtype=float).ravel()
        rows_c.append(j[:model.nx])
        rows_d.append(j[model.nx:])
    return (np.reshape(rows_c, (len(outputs), model.nx)),
            np.reshape(rows_d, (len(outputs), model.nu)))


def generate(controller: Controller, model: PlantModel, *, name: str, prefix: str,
             precision: str = "float64", study_params: Mapping[str, Any]) -> GeneratedCode:
    """The C module of a :class:`~recoilctl.design.laws.lqr.StateFeedback` (module docstring).

    Raises
    ------
    CodegenError
        For another controller class, a nonlinear integrated output, or bad names.
    """
    check_inputs(controller, StateFeedback, generator=controller.kind, name=name,
                 prefix=prefix, precision=precision)
    em = Emitter(prefix, precision)
    p, r = prefix, em.real
    nx, nu, nz = model.nx, model.nu, len(controller.internal_states)
    op = controller.operating_point
    integral = tuple(s.name[len("int_"):] for s in controller.internal_states)
    c_i, d_i = output_rows(model, integral) if nz else (np.zeros((0, nx)), np.zeros((0, nu)))
    k = np.asarray(controller.K, dtype=float)
    data = [limits(em, model), em.table("X_TRIM", op.x, "trim state x* [state units]"),
            em.table("U_TRIM", op.u, "trim command u* [control units]"),
            em.table("K_X", k[:, :nx], "K_x: rows = controls, columns = states")]
    if nz:
        data += [em.table("K_Z", k[:, nx:], "K_z: rows = controls, columns = integrators"),
                 em.table("C_I", c_i, "integrated outputs' rows over the state deviation"),
                 em.table("D_I", d_i, "... and over the command deviation")]
    body = [f"    {r} dx[{nx}], raw[{nu}];", "    int i, j;",
            f"    for (j = 0; j < {nx}; ++j) dx[j] = x[j] - X_TRIM[j];",
            f"    for (i = 0; i < {nu}; ++i) {{",
            f"        {r} kx = 0;",
            f"        for (j = 0; j < {nx}; ++j) kx += K_X[i][j] * dx[j];"]
    if nz:
        body += [f"        {r} kz = 0;",
                 f"        for (j = 0; j < {nz}; ++j) kz += K_Z[i][j] * s->z[j];",
                 "        raw[i] = U_TRIM[i] - kx - kz;"]
    else:
        body += ["        raw[i] = U_TRIM[i] - kx;"]
    body += ["    }"]
    if nz:
        body += [f"    for (i = 0; i < {nz}; ++i) {{", f"        {r} y = 0;",
                 f"        for (j = 0; j < {nx}; ++j) y += C_I[i][j] * dx[j];",
                 f"        for (j = 0; j < {nu}; ++j) y += D_I[i][j] * (raw[j] - U_TRIM[j]);",
                 f"        s->z[i] = s->z[i] + y / {em.num(controller.rate_hz)};", "    }"]
    body += [f"    for (i = 0; i < {nu}; ++i) u[i] = {p}_clip(raw[i], U_MIN[i], U_MAX[i]);",
             "    s->steps += 1;", "    (void)t_since_trigger_or_negative;", "    return 0;"]
    what = {"lqr": "linear-quadratic regulator", "place": "pole placement"}.get(
        controller.kind, controller.kind)
    doc = [f"Sampled state feedback ({what}) about trim: u = u* - K_x (x - x*) - K_z z,",
           f"integrators z_(k+1) = z_k + (y_i - y_i*) / f_s on: {', '.join(integral) or 'none'}.",
           f"Saturation: {'on' if controller.saturate else 'off'} (the returned command is "
           "always clipped to the actuator limits, as the plant applies it).",
           "t_since_trigger_or_negative is not used.",
           "Worst case: a fixed sequence of arithmetic, no iteration."]
    comment = comment_block(controller, model, study_params=study_params,
                            title=f"{name}: state feedback as C99", body=doc)
    fields = [f"{r} z[{max(nz, 1)}];  /* integrators (only the first {nz} are used) */",
              "unsigned long steps;"]
    header = header_text(em, name=name, comment=comment, nx=nx, nu=nu, nz=nz,
                         rate_hz=controller.rate_hz, state_fields=fields, stats=("steps",))
    source = feedback_source(em, name=name, tables=data, body=body, nz=nz)
    return GeneratedCode(name=name, prefix=prefix, kind=controller.kind, precision=precision,
                         header=header, source=source)
