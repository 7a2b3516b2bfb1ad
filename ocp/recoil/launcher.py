"""Launchers: free-recoil momentum, trunnion force, ballistics helpers and cited presets.

All quantities are SI; :func:`trunnion_force_imperial` alone keeps the thesis's printed units.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

from recoilctl.ocp.plants.params import param
from recoilctl.ocp.recoil.pulse import ANALYTIC_SHAPES, Pulse, RecoilError, check_number, pulse

GRAIN = 64.79891e-6
"""One grain [kg] (exact, 1/7000 of the international avoirdupois pound)."""
FOOT = 0.3048
"""One foot [m] (exact)."""
G_IMPERIAL = 32.174
"""Standard gravity [ft/s^2] as usually printed with Eq. (2.65) (9.80665/0.3048, rounded)."""


def _required(unit: str, description: str, **bounds: Any) -> Any:
    """A :func:`param` field without a default (the launcher must state it)."""
    return dataclasses.field(metadata=param(None, unit, description, **bounds).metadata)


def free_recoil_momentum(projectile_mass: float, muzzle_velocity: float,
                         charge_mass: float = 0.0, gas_velocity: float = 0.0) -> float:
    """Momentum given to a free launcher by one shot [N*s].

    .. math::
        I = m_p v_p + m_c v_c

    Parameters
    ----------
    projectile_mass, muzzle_velocity : float
        :math:`m_p` [kg] and :math:`v_p` [m/s].
    charge_mass, gas_velocity : float
        Propellant mass :math:`m_c` [kg] and its escape velocity :math:`v_c` [m/s].
    """
    return (check_number("projectile_mass", projectile_mass, "kg")
            * check_number("muzzle_velocity", muzzle_velocity, "m/s")
            + check_number("charge_mass", charge_mass, "kg", strict=False)
            * check_number("gas_velocity", gas_velocity, "m/s", strict=False))


def trunnion_force(projectile_mass: float, muzzle_velocity: float, charge_mass: float,
                   gas_velocity: float, recoiling_mass: float, recoil_length: float) -> float:
    """Average force that stops the recoiling mass within the recoil length [N].

    SI form of Eq. (2.65): the free-recoil energy :math:`I^2 / (2 m_G)` absorbed over :math:`L`.

    .. math::
        F = \\frac{(m_p v_p + m_c v_c)^2}{2 m_G L}

    Parameters
    ----------
    recoiling_mass : float
        :math:`m_G` [kg].
    recoil_length : float
        :math:`L` [m].
    """
    momentum = free_recoil_momentum(projectile_mass, muzzle_velocity, charge_mass, gas_velocity)
    return momentum**2 / (2 * check_number("recoiling_mass", recoiling_mass, "kg")
                          * check_number("recoil_length", recoil_length, "m"))


def trunnion_force_imperial(wP_lb: float, vP_fps: float, wC_lb: float, vC_fps: float,
                            wG_lb: float, L_ft: float, g: float = G_IMPERIAL) -> float:
    """Eq. (2.65) as printed, with weights [lb], velocities [ft/s], length [ft] -> force [lbf].

    .. math::
        F = \\frac{(w_P v_P + w_C v_C)^2}{2 g w_G L}   \\qquad (2.65)
    """
    momentum = (check_number("wP_lb", wP_lb, "lb") * check_number("vP_fps", vP_fps, "ft/s")
                + check_number("wC_lb", wC_lb, "lb", strict=False)
                * check_number("vC_fps", vC_fps, "ft/s", strict=False))
    return momentum**2 / (2 * check_number("g", g, "ft/s^2") * check_number("wG_lb", wG_lb, "lb")
                          * check_number("L_ft", L_ft, "ft"))


def barrel_time(barrel_length: float, muzzle_velocity: float) -> float:
    """Time the projectile spends in the barrel [s].

    .. math::
        t_b = \\frac{2 L}{v_p}

    Exact for uniform acceleration from rest, and for any force pulse symmetric in time
    (rectangle, parabola, half-sine): the mean velocity in the barrel is then :math:`v_p / 2`.
    """
    return (2 * check_number("barrel_length", barrel_length, "m")
            / check_number("muzzle_velocity", muzzle_velocity, "m/s"))


def time_of_flight(range_m: float, velocity: float) -> float:
    """Time to cover ``range_m`` [m] at constant ``velocity`` [m/s] (no drag) [s]."""
    return check_number("range_m", range_m, "m", strict=False) / check_number(
        "velocity", velocity, "m/s")


def drop(range_m: float, velocity: float, g: float = 9.81) -> float:
    """Gravity drop over ``range_m`` [m] fired level at ``velocity`` [m/s] (no drag) [m].

    .. math::
        \\Delta y = \\tfrac{1}{2} g t^2, \\quad t = \\frac{R}{v}
    """
    return 0.5 * check_number("g", g, "m/s^2") * time_of_flight(range_m, velocity)**2


@dataclass(frozen=True, kw_only=True)
class Launcher:
    """A projectile launcher and the recoil pulse it applies to its mount.

    Numeric fields are SI (``dispersion_deg`` in degrees); ``source`` cites every number.
    """

    name: str = dataclasses.field(metadata={"description": "preset identifier"})
    projectile_mass: float = _required("kg", "projectile mass m_p", minimum=0.0)
    muzzle_velocity: float = _required("m/s", "muzzle velocity v_p", minimum=0.0)
    charge_mass: float = param(0.0, "kg", "propellant charge mass m_c", minimum=0.0,
                               strict=False)
    gas_velocity: float = param(0.0, "m/s", "propellant gas escape velocity v_c", minimum=0.0,
                                strict=False)
    barrel_length: float = _required("m", "barrel length L", minimum=0.0)
    mass: float = _required("kg", "mass of the launcher itself", minimum=0.0)
    pulse_duration: float = _required("s", "duration of the recoil pulse", minimum=0.0)
    shape: str = dataclasses.field(default="parabola", metadata={
        "description": f"pulse shape, one of {', '.join(ANALYTIC_SHAPES)}"})
    dispersion_deg: float = param(0.0, "deg", "angular precision: full cone angle of the shot "
                                  "group seen from the muzzle (thesis §5.1 method)",
                                  minimum=0.0, strict=False)
    source: str = dataclasses.field(default="", metadata={"description": "citations"})

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise RecoilError(f"name: must be a non-empty string (got {self.name!r})")
        if self.shape not in ANALYTIC_SHAPES:
            raise RecoilError(f"shape: must be one of {', '.join(ANALYTIC_SHAPES)} "
                              f"(got {self.shape!r})")
        for f in dataclasses.fields(self):
            if "unit" in f.metadata:
                check_number(f.name, getattr(self, f.name), f.metadata["unit"],
                             minimum=f.metadata["minimum"], strict=f.metadata["strict"])

    @property
    def impulse(self) -> float:
        """Free-recoil momentum :math:`m_p v_p + m_c v_c` [N*s]."""
        return free_recoil_momentum(self.projectile_mass, self.muzzle_velocity, self.charge_mass,
                                    self.gas_velocity)

    @property
    def barrel_time(self) -> float:
        """Uniform-acceleration barrel time :math:`2 L / v_p` [s] (may differ from the pulse)."""
        return barrel_time(self.barrel_length, self.muzzle_velocity)

    def pulse(self) -> Pulse:
        """The recoil pulse: :attr:`impulse` over ``pulse_duration`` with ``shape``."""
        return pulse(self.shape, impulse=self.impulse, duration=self.pulse_duration)


_THESIS = "Hebbar, M.Tech. thesis, IIT Bombay 2019"

PRESETS = MappingProxyType({launcher.name: launcher for launcher in (
    Launcher(
        name="thesis-32acp", projectile_mass=60 * GRAIN, muzzle_velocity=300.0,
        charge_mass=0.13e-3, gas_velocity=4000 * FOOT, barrel_length=91.44e-3, mass=0.68,
        pulse_duration=0.59285e-3, shape="parabola", dispersion_deg=1.5,
        source=(f"{_THESIS}: .32 Ashani Mark-II pistol, §2.6 / Fig. 2.7: barrel 91.44 mm, "
                "mass 0.68 kg, muzzle velocity 300 m/s; pulse duration = the thesis barrel time "
                "0.59285 ms (§2.6; 2L/v would give 0.6096 ms); inverted-parabola pulse of "
                "Fig. 4.22; dispersion 1.5 deg = angular precision measured in §5.1 (for the "
                "experimental launcher, taken as the benchmark). Not in the thesis: projectile "
                "60 gr = 3.888 g, a standard .32 ACP bullet weight whose catalogue velocity "
                "(~296 m/s) matches the 300 m/s; propellant 0.13 g (~2 gr, a typical .32 ACP "
                "charge) escaping at 4000 ft/s = 1219.2 m/s (free-recoil convention). Impulse "
                "1.166 + 0.158 = 1.33 N*s: about 1.3 N*s over 0.6 ms.")),
    Launcher(
        name="air-rifle-177", projectile_mass=0.55e-3, muzzle_velocity=240.0,
        barrel_length=0.45, mass=1.0, pulse_duration=barrel_time(0.45, 240.0),
        shape="parabola", dispersion_deg=1.5,
        source=(".177 (4.5 mm) diabolo pellet 0.55 g (8.44 gr, a common weight) at 240 m/s "
                "(~790 ft/s, a typical full-power spring-piston rifle), barrel 0.45 m; no "
                "propellant charge (air mass neglected; the piston's own two-way recoil is not "
                "modelled, only the net momentum); pulse duration = 2L/v = 3.75 ms; mass 1.0 kg "
                "= a compact barrelled action sized to a multirotor payload (a complete "
                "full-power spring rifle is ~3 kg); dispersion 1.5 deg = the air gun's angular "
                f"precision measured in {_THESIS}, §5.1; parabola pulse as thesis Fig. 4.22. "
                "About 0.13 N*s over 3.7 ms.")),
    Launcher(
        name="paintball", projectile_mass=3.0e-3, muzzle_velocity=90.0,
        barrel_length=0.30, mass=1.0, pulse_duration=barrel_time(0.30, 90.0),
        shape="parabola", dispersion_deg=2.0,
        source=(".68 cal (17.3 mm) paintball 3.0 g at 90 m/s (~295 ft/s, under the usual "
                "300 ft/s field limit), barrel 0.30 m (~12 in); no charge (CO2/HPA gas mass "
                "neglected); pulse duration = 2L/v = 6.67 ms; marker mass 1.0 kg (a typical "
                "mechanical marker without hopper and tank); dispersion 2.0 deg is an assumption "
                "(an unrifled ball grouping ~1 m at 30 m), not a measurement; parabola pulse as "
                f"{_THESIS}, Fig. 4.22. About 0.27 N*s over 7 ms.")),
)})
"""Cited launcher presets by name (read-only)."""


def preset(name: str) -> Launcher:
    """Return the preset launcher ``name`` (one of :data:`PRESETS`)."""
    try:
        return PRESETS[name]
    except KeyError:
        raise RecoilError(f"unknown launcher preset {name!r}; valid names: "
                          f"{', '.join(PRESETS)}") from None
