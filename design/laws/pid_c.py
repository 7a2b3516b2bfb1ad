"""C for the thesis's planar PID (:mod:`recoilctl.design.laws.pid`): the law of Table 5.6, its
saturation, conditional-integration anti-windup and :math:`z_{k+1} = z_k + e_k / f_s`.

The arithmetic follows the Python law term by term (errors, efforts, the exact inverse of
:math:`F_1 + F_2 = T`, :math:`F_2 L_2 - F_1 L_1 = M`), so that the commands agree to rounding.
"""

from __future__ import annotations

from typing import Any, Mapping

import numpy as np

from recoilctl.design.codegen.cwrite import (Emitter, GeneratedCode, allclose_expr, check_inputs,
                                             comment_block, feedback_source, header_text, limits)
from recoilctl.design.controller import Controller
from recoilctl.design.laws.pid import AXES, PlanarPID, _levers
from recoilctl.ocp.plants.model import PlantModel

_RATES = {"theta": "theta_dot", "x": "x_dot", "y": "y_dot"}


def generate(controller: Controller, model: PlantModel, *, name: str, prefix: str,
             precision: str = "float64", study_params: Mapping[str, Any]) -> GeneratedCode:
    """The C module of a :class:`~recoilctl.design.laws.pid.PlanarPID` (module docstring).

    Raises
    ------
    CodegenError
        For another controller class, or bad names.
    """
    check_inputs(controller, PlanarPID, generator="pid", name=name, prefix=prefix,
                 precision=precision)
    em = Emitter(prefix, precision)
    p, r, n = prefix, em.real, em.num
    names = model.state_names()
    gains, ref = controller.gains, controller.setpoint
    integrated = [s.name[len("int_"):] for s in controller.internal_states]
    l1, l2 = _levers(model)
    saturate = controller.settings.saturate
    anti_windup = controller.settings.anti_windup
    nz = len(integrated)

    body = [f"    const {r} *z = s->z;"] if nz else []
    body += [f"    {r} raw[2];", "    int i;"]
    for a in AXES:
        if a not in names:
            continue
        terms = [f"{n(gains[f'kp_{a}'])} * e_{a}"]
        if a in integrated:
            terms.append(f"{n(gains[f'ki_{a}'])} * z[{integrated.index(a)}]")
        terms.append(f"{n(gains[f'kd_{a}'])} * x[{names.index(_RATES[a])}]")
        body += [f"    const {r} e_{a} = x[{names.index(a)}] - {n(ref[a])};  /* {a} error */",
                 f"    const {r} effort_{a} = {' + '.join(terms)};"]
    effort = {a: f"effort_{a}" if a in names else n(0.0) for a in AXES}
    body += [f"    const {r} thrust = {n(float(np.sum(controller.operating_point.u)))} - "
             f"{effort['y']};  /* F1 + F2 [N] */",
             f"    const {r} torque = -{effort['theta']} + {effort['x']};  /* F2 L2 - F1 L1 "
             "[N m] */",
             f"    raw[0] = (thrust * {n(l2)} - torque) / {n(l1 + l2)};",
             f"    raw[1] = (thrust * {n(l1)} + torque) / {n(l1 + l2)};"]
    held = "0"
    if saturate:
        body += ["    for (i = 0; i < 2; ++i) {",
                 f"        const {r} v = {p}_clip(raw[i], U_MIN[i], U_MAX[i]);"]
        if anti_windup and nz:
            body += [f"        if (!{allclose_expr(em, 'v', 'raw[i]')}) held = 1;"]
        body += ["        raw[i] = v;", "    }"]
    if anti_windup and saturate and nz:
        body.insert(0, "    int held = 0;  /* anti-windup: a command was clipped */")
        held = "held"
    if nz:
        errors = [f"e_{a}" for a in integrated]
        body += [f"    if (!{held}) {{"] + [
            f"        s->z[{i}] = s->z[{i}] + {e} / {n(controller.rate_hz)};"
            for i, e in enumerate(errors)] + ["    }"]
    body += ["    for (i = 0; i < 2; ++i) u[i] = "
             f"{p}_clip(raw[i], U_MIN[i], U_MAX[i]);",
             "    s->steps += 1;", "    (void)t_since_trigger_or_negative;", "    return 0;"]

    doc = ["Planar PID of thesis Table 5.6: e = q - q_ref on theta, x, y, derivatives on the",
           "measured rates, F1 + F2 = T* - PID_y, F2 L2 - F1 L1 = -PID_theta + PID_x.",
           f"Saturation: {'on' if saturate else 'off'}; anti-windup (conditional integration, "
           f"numpy.allclose band): {'on' if anti_windup and saturate else 'off'}.",
           f"Integrators z_(k+1) = z_k + e_k / f_s on: {', '.join(integrated) or 'none'}.",
           "t_since_trigger_or_negative is not used (the law does not anticipate shots).",
           "Worst case: a fixed sequence of arithmetic, no iteration."]
    comment = comment_block(controller, model, study_params=study_params,
                            title=f"{name}: planar PID as C99", body=doc)
    fields = [f"{r} z[{max(nz, 1)}];  /* integrators (only the first {nz} are used) */",
              "unsigned long steps;"]
    header = header_text(em, name=name, comment=comment, nx=model.nx, nu=model.nu, nz=nz,
                         rate_hz=controller.rate_hz, state_fields=fields, stats=("steps",))
    source = feedback_source(em, name=name, tables=[limits(em, model)], body=body, nz=nz)
    return GeneratedCode(name=name, prefix=prefix, kind=controller.kind, precision=precision,
                         header=header, source=source)
