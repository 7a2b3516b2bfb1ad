"""The thesis's six PID configurations (Fig. 5.5/5.6) as named presets, mapped to SI gains.

The thesis tuned its rig's firmware by hand, in units it does not state; taken as SI the gains
give an unstable loop on any of the models here (kp_theta = 100 N m/rad with kd_theta = 0.5
N m s/rad is a 55 rad/s, zeta = 0.14 pitch loop on a 0.033 kg m^2 frame with 20 ms motors).
What the table does fix is the *structure* of each experiment (which terms are active) and the
*ratios* between experiments. A preset therefore keeps both and scales each term from a
reference design, the SI equivalent of the thesis's best configuration (no. 6):

.. math:: k_j^{(c)} = k_j^{ref}\\, \\frac{k_j^{thesis,(c)}}{k_j^{thesis,(6)}}

for every term ``j`` that configuration ``c`` uses (0 where the thesis has "NA").
"""

from __future__ import annotations

from dataclasses import dataclass
from types import MappingProxyType
from typing import Mapping

from recoilctl.design.controller import ControllerError


@dataclass(frozen=True)
class ThesisConfiguration:
    """One row of thesis Fig. 5.6: gains as printed and the measured results.

    Parameters
    ----------
    name : str
        Preset name.
    experiment : int
        Experiment number in Fig. 5.5 (1-6).
    description : str
        The thesis's "type of experiment".
    gains : Mapping[str, float]
        Gains as printed (thesis units), by this project's gain names.
    precision_deg, accuracy_offset_deg, settling_time_s : float
        Measured precision [deg], accuracy offset [deg] and settling time [s].
    """

    name: str
    experiment: int
    description: str
    gains: Mapping[str, float]
    precision_deg: float
    accuracy_offset_deg: float
    settling_time_s: float


def _row(name: str, experiment: int, description: str, gains: dict[str, float],
         precision: float, accuracy: float, settling: float) -> ThesisConfiguration:
    return ThesisConfiguration(name, experiment, description, MappingProxyType(gains),
                               precision, accuracy, settling)


THESIS_CONFIGURATIONS: tuple[ThesisConfiguration, ...] = (
    _row("thesis-pd-1", 1, "PD controller for theta", {"kp_theta": 10, "kd_theta": 0.1},
         8.5, 0.5, 1.7),
    _row("thesis-pd-2", 2, "PD controller for theta", {"kp_theta": 100, "kd_theta": 0.05},
         8.0, 0.5, 1.8),
    _row("thesis-pid-3", 3, "PID controller for theta",
         {"kp_theta": 100, "kd_theta": 0.05, "ki_theta": 0.005}, 5.166, 1.03, 1.8),
    _row("thesis-pid-4", 4, "PID controller for theta",
         {"kp_theta": 100, "kd_theta": 0.5, "ki_theta": 0.05}, 3.044, 0.0, 1.9),
    _row("thesis-pid-px-5", 5, "PID controller for theta and x state (P on x)",
         {"kp_theta": 100, "kd_theta": 0.5, "ki_theta": 0.05, "kp_x": 50}, 3.348, 0.0, 0.5),
    _row("thesis-pid-pdx-6", 6, "PID controller for theta and x state (PD on x)",
         {"kp_theta": 100, "kd_theta": 0.5, "ki_theta": 0.05, "kp_x": 50, "kd_x": 0.5},
         3.025, 0.0, 0.41),
)
PRESETS: Mapping[str, ThesisConfiguration] = MappingProxyType(
    {c.name: c for c in THESIS_CONFIGURATIONS})
REFERENCE = THESIS_CONFIGURATIONS[-1]
REFERENCE_TERMS = tuple(REFERENCE.gains)


def preset_gains(name: str, reference: Mapping[str, float]) -> dict[str, float]:
    """SI gains of the thesis configuration ``name`` scaled from ``reference``.

    Parameters
    ----------
    name : str
        One of :data:`PRESETS`.
    reference : Mapping[str, float]
        SI gains of configuration 6 for ``kp_theta, kd_theta, ki_theta, kp_x, kd_x``; other
        gains in it (e.g. an altitude loop the rig does not need) are passed through unchanged.

    Raises
    ------
    ControllerError
        For an unknown preset or a reference missing one of the five terms.
    """
    if name not in PRESETS:
        raise ControllerError(f"unknown PID preset {name!r}; expected one of "
                              f"{', '.join(PRESETS)}")
    missing = [k for k in REFERENCE_TERMS if k not in reference]
    if missing:
        raise ControllerError(f"the reference gains lack {', '.join(missing)}")
    config = PRESETS[name]
    gains = {k: float(v) for k, v in reference.items() if k not in REFERENCE_TERMS}
    for term in REFERENCE_TERMS:
        ratio = config.gains.get(term, 0.0) / REFERENCE.gains[term]
        gains[term] = float(reference[term]) * ratio
    return gains


def reference_gains(kp_theta: float, kd_theta: float, *, inertia: float, g: float,
                    integral_ratio: float = 0.1, outer_ratio: float = 0.2) -> dict[str, float]:
    """SI gains for configuration 6 built around a tuned pitch PD.

    The integral corner sits ``integral_ratio`` below the pitch loop's natural frequency
    :math:`\\omega_\\theta = \\sqrt{k_{p,\\theta}/I}`, and the x loop is a critically damped
    outer loop at :math:`\\omega_x = r\\,\\omega_\\theta` (``r = outer_ratio``): with
    :math:`\\ddot x \\approx -g\\,\\theta_{cmd}` and
    :math:`\\theta_{cmd} = (k_{p,x} x + k_{d,x} \\dot x)/k_{p,\\theta}`,

    .. math:: k_{i,\\theta} = \\rho\\,\\omega_\\theta k_{p,\\theta},\\quad
              k_{p,x} = \\omega_x^2 k_{p,\\theta}/g,\\quad k_{d,x} = 2\\omega_x k_{p,\\theta}/g

    Parameters
    ----------
    kp_theta, kd_theta : float
        Tuned pitch gains [N m/rad, N m s/rad].
    inertia : float
        Pitch inertia [kg m^2].
    g : float
        Gravitational acceleration [m/s^2].
    """
    w_theta = (kp_theta / inertia) ** 0.5
    w_x = outer_ratio * w_theta
    return {"kp_theta": kp_theta, "kd_theta": kd_theta,
            "ki_theta": integral_ratio * w_theta * kp_theta,
            "kp_x": w_x ** 2 * kp_theta / g, "kd_x": 2.0 * w_x * kp_theta / g}
