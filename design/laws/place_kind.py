"""The ``place`` kind: pole placement about trim.

In the main job the target is the Bryson LQR's closed loop with every complex pair damped to
at least :data:`MIN_ZETA`: the LQR's speed, better damped.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from recoilctl.design.laws.place_c import generate as codegen
from recoilctl.design.controller import Controller
from recoilctl.design.kind import (CandidateBase, DesignFactory, DesignKind, DesignSpec, Option,
                                   OptionError, number)
from recoilctl.design.laws.lqr_kind import DISCRETE, bryson, rebuild_state_feedback
from recoilctl.design.laws.place import place

MIN_ZETA = 0.7
"""Smallest damping ratio of the main job's placement target."""


def parse_poles(value: Any) -> tuple[complex, ...]:
    """A list of s-plane poles [1/s]; a complex pole as ``[re, im]``, with its conjugate."""
    if not isinstance(value, list) or not value:
        raise OptionError(f"must be a list (got {value!r})")
    poles = []
    for i, p in enumerate(value):
        if isinstance(p, list) and len(p) == 2:
            poles.append(complex(number(p[0], f"[{i}][0]"), number(p[1], f"[{i}][1]")))
        else:
            poles.append(complex(number(p, f"[{i}]")))
    return tuple(poles)


OPTIONS = (
    Option("poles", "1/s", "closed-loop poles, one per state; a complex pole as [re, im], "
           "with its conjugate", parse_poles, required=True),
    DISCRETE,
)


def build(spec: DesignSpec) -> Controller:
    """Pole placement of ``spec``."""
    return place(spec.model, spec.op, poles=spec.options["poles"], rate_hz=spec.rate_hz,
                 discrete=spec.options.get("discrete", True), saturate=spec.saturate)


def damped_poles(lqr_ctrl: Controller, rate_hz: float, *, min_zeta: float = MIN_ZETA
                 ) -> list[complex]:
    """The LQR's closed-loop poles [1/s] with every complex pair damped to ``min_zeta``."""
    extra = lqr_ctrl.gain_table().extra
    z = np.array(extra["closed_loop_poles"]["real"]) + 1j * np.array(
        extra["closed_loop_poles"]["imag"])
    poles = []
    for p in np.log(z) * rate_hz:
        if abs(p.imag) > 1e-9:
            wn = abs(p)
            zeta = max(-p.real / wn, min_zeta)
            p = complex(-zeta * wn, np.sign(p.imag) * wn * np.sqrt(1 - zeta ** 2))
        poles.append(p if abs(p.imag) > 1e-9 else complex(p.real, 0.0))
    return poles


def candidates(base: CandidateBase) -> dict[str, DesignFactory]:
    """Placement at the Bryson LQR's poles, pairs damped to ``MIN_ZETA``."""
    def factory(shots: tuple[float, ...], jitter: float) -> Controller:
        poles = damped_poles(bryson(base.model, base.op, rate_hz=base.rate_hz),
                             base.rate_hz)
        return place(base.model, base.op, poles=poles, rate_hz=base.rate_hz)
    return {"place": factory}


KIND = DesignKind(name="place", summary="pole placement about trim (discrete by default)",
                  build=build, rebuild=rebuild_state_feedback, options=OPTIONS,
                  candidates=candidates, codegen=codegen)
