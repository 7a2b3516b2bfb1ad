"""Thesis §3.2 steps 5-6: choose the equivalent system's stiffness, damp it critically and
invert the gains -> spring/damper relationship for the gains that give it."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any, Mapping

import numpy as np
from scipy.optimize import root

from recoilctl.design.analogy.gain_relationship import Relationship
from recoilctl.design.analogy.tuning_error import TuningError

BANDWIDTH_FRACTION = 0.25
"""Default target :math:`\\omega_n` as a fraction of the motor-lag corner :math:`1/\\tau_m`."""


@dataclass(frozen=True)
class GainChoice:
    """Steps 5-6: the target equivalent system and the gains the relationship gives for it.

    Parameters
    ----------
    gains : Mapping[str, float]
        The swept loop's gains: the relationship's base gains with the chosen ``kp_theta``,
        ``kd_theta``.
    zeta, wn : float
        Target damping ratio [1] and natural frequency [rad/s].
    k_eq, c_eq, i_eq : float
        Target stiffness, damping and the relationship's inertia at the chosen gains.
    rule : str
        How the stiffness was chosen.
    inside_grid : bool
        Whether the gains lie inside the swept ranges (else the law was extrapolated).
    """

    gains: Mapping[str, float]
    zeta: float
    wn: float
    k_eq: float
    c_eq: float
    i_eq: float
    rule: str
    inside_grid: bool

    def as_dict(self) -> dict[str, Any]:
        """Plain data."""
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)} | {
            "gains": dict(self.gains)}


def _solve_for_wn(rel: Relationship, zeta: float, wn: float) -> np.ndarray:
    """Gains with :math:`k = I\\omega_n^2`, :math:`c = 2\\zeta\\omega_n I`: linear in the gains."""
    k, c, i = rel.k_eq, rel.c_eq, rel.i_eq
    two = 2.0 * zeta * wn
    lhs = np.array([[k.per_kp - i.per_kp * wn**2, k.per_kd - i.per_kd * wn**2],
                    [c.per_kp - two * i.per_kp, c.per_kd - two * i.per_kd]])
    rhs = np.array([i.const * wn**2 - k.const, two * i.const - c.const])
    try:
        return np.linalg.solve(lhs, rhs)
    except np.linalg.LinAlgError:
        raise TuningError(f"the relationship cannot be inverted at wn = {wn:.6g} rad/s") from None


def _natural_frequency(rel: Relationship, wn: float | None) -> tuple[float, str]:
    """The target :math:`\\omega_n` [rad/s] by :func:`pick_gains`'s rules, and the rule."""
    if wn is not None:
        rule = f"given natural frequency wn = {wn:.6g} rad/s"
    elif rel.tau_motor > 0:
        wn = BANDWIDTH_FRACTION / rel.tau_motor
        rule = (f"actuator bandwidth bound wn = {BANDWIDTH_FRACTION:g} / tau_motor = "
                f"{wn:.6g} rad/s")
    else:
        base = [rel.base_gains.get(g) for g in ("kp_theta", "kd_theta")]
        if None in base:
            raise TuningError("give wn or k_eq: the plant has no motor lag and the base gains "
                              "no kp_theta, kd_theta whose stiffness to keep")
        wn = float(np.sqrt(rel.k_eq(*base) / rel.i_eq(*base)))
        rule = f"natural frequency at the base gains, wn = {wn:.6g} rad/s"
    if not wn > 0:
        raise TuningError(f"wn: must be > 0 rad/s (got {wn!r})")
    return float(wn), rule


def pick_gains(relationship: Relationship, *, zeta: float = 1.0, wn: float | None = None,
               k_eq: float | None = None) -> GainChoice:
    """Steps 5-6: choose the equivalent system, damp it, invert the relationship.

    The stiffness follows the first rule that applies: ``k_eq`` if given; else
    :math:`k = I_{eq}\\omega_n^2` with ``wn`` if given; else with the actuator bandwidth bound
    :math:`\\omega_n = 1/(4\\tau_m)` (``BANDWIDTH_FRACTION`` of the motor-lag corner); else,
    with ideal motors, the natural frequency the relationship gives at the base gains. The
    damping is the critical one scaled by ``zeta`` (the critical-damping method of step 5),

    .. math:: c = 2\\zeta\\sqrt{k\\,I_{eq}}

    and :math:`(k_{p,\\theta}, k_{d,\\theta})` solve the relationship's laws
    (:func:`recoilctl.design.analogy.gain_relationship.fit_relationship`) for that
    :math:`(k, c)`, with :math:`I_{eq}` itself from its law at the new gains.

    Parameters
    ----------
    relationship : Relationship
        Step 4.
    zeta : float
        Target damping ratio [1], > 0 (1 = critical).
    wn : float, optional
        Target natural frequency [rad/s].
    k_eq : float, optional
        Target stiffness [relationship's ``k_eq`` unit]; overrides ``wn``.

    Raises
    ------
    TuningError
        If the laws give non-positive gains or inertia, or no stiffness rule applies.
    """
    rel = relationship
    if not zeta > 0:
        raise TuningError(f"zeta: must be > 0 (got {zeta!r})")
    if k_eq is None:
        wn, rule = _natural_frequency(rel, wn)
        gains = _solve_for_wn(rel, zeta, wn)
    else:
        rule = f"given stiffness k_eq = {k_eq:.6g} {rel.k_eq.unit}"

        def equations(v: np.ndarray) -> np.ndarray:
            inertia = max(float(rel.i_eq(*v)), 0.0)
            return np.array([rel.k_eq(*v) - k_eq,
                             rel.c_eq(*v) - 2.0 * zeta * np.sqrt(k_eq * inertia)])

        guess = np.sqrt(k_eq / rel.i_eq.const) if k_eq > 0 and rel.i_eq.const > 0 else 1.0
        sol = root(equations, _solve_for_wn(rel, zeta, guess))
        if not sol.success:
            raise TuningError(f"no gains give k_eq = {k_eq:.6g}: {sol.message}")
        gains = sol.x
    kp, kd = (float(v) for v in gains)
    stiffness, inertia = float(rel.k_eq(kp, kd)), float(rel.i_eq(kp, kd))
    if not (kp > 0 and kd > 0 and inertia > 0 and stiffness > 0):
        raise TuningError(f"the {rel.method} relationship gives kp_theta = {kp:.4g}, kd_theta "
                          f"= {kd:.4g}, k_eq = {stiffness:.4g}, I_eq = {inertia:.4g} for "
                          f"zeta = {zeta:g} ({rule}); an affine law does not describe this "
                          f"channel (residuals k {rel.k_eq.residual:.2g}, c "
                          f"{rel.c_eq.residual:.2g}, I {rel.i_eq.residual:.2g})")
    inside = (rel.kp_range[0] <= kp <= rel.kp_range[1]
              and rel.kd_range[0] <= kd <= rel.kd_range[1])
    return GainChoice(gains=MappingProxyType({**rel.base_gains, "kp_theta": kp,
                                              "kd_theta": kd}),
                      zeta=float(zeta), wn=float(np.sqrt(stiffness / inertia)),
                      k_eq=stiffness, c_eq=float(rel.c_eq(kp, kd)), i_eq=inertia, rule=rule,
                      inside_grid=inside)
