"""Thesis §3.2 steps 4-6: gains -> spring/damper relationship, critical damping, confirmation.

:func:`recoilctl.design.analogy.grid.sweep` (steps 1-3) tabulates the equivalent system
:math:`I_{eq}\\ddot\\theta + c_{eq}\\dot\\theta + k_{eq}\\theta = \\tau` over a gain grid;
:func:`fit_relationship` fits an affine law to it (step 4), :func:`pick_gains` chooses a
stiffness and the critical damping and inverts the law (steps 5-6), :func:`confirm` checks the
result on the linear closed loop, and :func:`tune` runs all of it. The check on the nonlinear
model is validation's (:func:`recoilctl.validate.confirm.confirm_nonlinear`).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any, Mapping, Sequence

import numpy as np
from scipy.optimize import root

from recoilctl.design.laws.pid import GAIN_UNITS, planar_pid
from recoilctl.design.analogy.grid import AnalogySweep, record_lengths, sweep
from recoilctl.linearize.linear_model import linearize
from recoilctl.linearize.second_order import (MAX_SAMPLES, FitError, SecondOrderFit, dominant_pair,
                                              fit_least_squares, fit_log_decrement)
from recoilctl.linearize.transfer import TransferEntry, impulse, transfer_matrix
from recoilctl.ocp.plants.model import PlantModel
from recoilctl.ocp.plants.trim import OperatingPoint

BANDWIDTH_FRACTION = 0.25
"""Default target :math:`\\omega_n` as a fraction of the motor-lag corner :math:`1/\\tau_m`."""
MAX_RECORD = 10.0
"""Longest response record the confirmation fits [s]."""


class TuningError(ValueError):
    """The analogy gives no usable gains (too few stable points, or non-positive gains)."""


@dataclass(frozen=True)
class AffineFit:
    """One equivalent-system quantity as an affine function of the swept gains.

    .. math:: q = q_0 + q_{k_p} k_{p,\\theta} + q_{k_d} k_{d,\\theta}

    Parameters
    ----------
    quantity : str
        ``"k_eq"``, ``"c_eq"`` or ``"i_eq"``.
    unit : str
        Unit of :math:`q` (``per_kp``/``per_kd`` are per unit of the gain).
    const, per_kp, per_kd : float
        :math:`q_0`, :math:`q_{k_p}`, :math:`q_{k_d}`.
    residual : float
        RMS of the residuals over RMS of :math:`q` on the fitted points [1].
    """

    quantity: str
    unit: str
    const: float
    per_kp: float
    per_kd: float
    residual: float

    def __call__(self, kp: Any, kd: Any) -> Any:
        """:math:`q` at ``kp_theta`` [N*m/rad], ``kd_theta`` [N*m*s/rad]."""
        return self.const + self.per_kp * np.asarray(kp) + self.per_kd * np.asarray(kd)

    def as_dict(self) -> dict[str, Any]:
        """Coefficients, their units and the residual as plain data."""
        return {"quantity": self.quantity, "const": self.const, "per_kp_theta": self.per_kp,
                "per_kd_theta": self.per_kd, "residual": self.residual,
                "units": {"const": self.unit,
                          "per_kp_theta": f"{self.unit} per {GAIN_UNITS['kp_theta']}",
                          "per_kd_theta": f"{self.unit} per {GAIN_UNITS['kd_theta']}"}}


@dataclass(frozen=True)
class Relationship:
    """Step 4's empirical law between the swept gains and the equivalent system.

    Parameters
    ----------
    method : str
        Which fit of the sweep it came from: ``"exact"`` or ``"thesis"``.
    k_eq, c_eq, i_eq : AffineFit
        Stiffness, damping and inertia laws.
    points : int
        Grid points fitted (those where the method's fit exists).
    kp_range, kd_range : tuple of float
        Span of the fitted gains [N*m/rad], [N*m*s/rad].
    base_gains : Mapping[str, float]
        The sweep's fixed gains (the chosen gains are these with new ``kp_theta``/``kd_theta``).
    tau_motor : float
        The plant's motor time constant [s].
    plant : str
        Plant name.
    channel : tuple of str
        ``(input, output)`` of the swept channel.
    """

    method: str
    k_eq: AffineFit
    c_eq: AffineFit
    i_eq: AffineFit
    points: int
    kp_range: tuple[float, float]
    kd_range: tuple[float, float]
    base_gains: Mapping[str, float]
    tau_motor: float
    plant: str
    channel: tuple[str, str]

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready coefficients, residuals and provenance."""
        return {"method": self.method, "points": self.points, "plant": self.plant,
                "channel": list(self.channel), "kp_range": list(self.kp_range),
                "kd_range": list(self.kd_range),
                **{q.quantity: q.as_dict() for q in (self.k_eq, self.c_eq, self.i_eq)}}


def fit_relationship(result: AnalogySweep, *, method: str = "exact") -> Relationship:
    """Step 4: least-squares affine laws for :math:`k_{eq}`, :math:`c_{eq}`, :math:`I_{eq}`.

    .. math::
        k_{eq} &= a_0 + a_1 k_{p,\\theta} + a_2 k_{d,\\theta} \\\\
        c_{eq} &= b_0 + b_1 k_{p,\\theta} + b_2 k_{d,\\theta} \\\\
        I_{eq} &= d_0 + d_1 k_{p,\\theta} + d_2 k_{d,\\theta}

    over the grid points where ``method``'s fit exists (a stable channel with a dominant pole
    pair, and for the thesis route an oscillating response). Physically, for :math:`I\\ddot\\theta =
    \\tau - k_p\\theta - k_d\\dot\\theta` (ideal motors, no x loop) the torque channel is
    :math:`1/(I s^2 + k_d s + k_p)` and the laws are exact: :math:`a = (0, 1, 0)`, :math:`b = (0, 0,
    1)`, :math:`d = (I, 0, 0)`, zero residuals. A motor lag adds a pole and the x loop a pole pair
    to the channel, so the dominant pair, and with it the laws, depart from that; the residuals
    measure how far an affine law still holds.

    Parameters
    ----------
    result : AnalogySweep
        Steps 1-3.
    method : str
        ``"exact"`` (dominant pair, default: it exists at over-damped points too, where the
        log decrement has nothing to measure, so critical damping is inside the data rather
        than extrapolated) or ``"thesis"``.

    Raises
    ------
    TuningError
        With fewer than three fitted points, or gains that do not vary in both directions.
    """
    fit = result.fit(method)
    mask = fit.valid
    kp, kd = np.meshgrid(result.kp_values, result.kd_values, indexing="ij")
    design = np.column_stack([np.ones(int(mask.sum())), kp[mask], kd[mask]])
    if design.shape[0] < 3 or np.linalg.matrix_rank(design) < 3:
        raise TuningError(f"the {method} fit exists at {design.shape[0]} grid point(s); an "
                          "affine law in kp_theta and kd_theta needs three not on one line")
    units = result.units()
    laws = []
    for name in ("k_eq", "c_eq", "i_eq"):
        q = getattr(fit, name)[mask]
        coef = np.linalg.lstsq(design, q, rcond=None)[0]
        rms = float(np.sqrt(np.mean((design @ coef - q)**2)) / np.sqrt(np.mean(q**2)))
        laws.append(AffineFit(name, units[name], *(float(v) for v in coef), residual=rms))
    return Relationship(method=method, k_eq=laws[0], c_eq=laws[1], i_eq=laws[2],
                        points=design.shape[0],
                        kp_range=(float(kp[mask].min()), float(kp[mask].max())),
                        kd_range=(float(kd[mask].min()), float(kd[mask].max())),
                        base_gains=result.base_gains, tau_motor=result.tau_motor,
                        plant=result.plant, channel=(result.input.name, result.output.name))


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

    and :math:`(k_{p,\\theta}, k_{d,\\theta})` solve :func:`fit_relationship`'s laws for that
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


def _fit_dict(fit: SecondOrderFit | None) -> dict[str, Any] | None:
    """A fit as JSON-ready data (``nan``, e.g. the dominant pair's fit error, as ``None``)."""
    if fit is None:
        return None
    return {k: None if np.isnan(v) else v for k, v in fit.as_dict().items()} | {
        "method": fit.method}


@dataclass(frozen=True)
class Confirmation:
    """The chosen gains checked on the linear and (:mod:`recoilctl.validate.confirm`) on the
    nonlinear closed loop.

    Parameters
    ----------
    gains : Mapping[str, float]
        The gains checked.
    channel : tuple of str
        ``(input, output)``.
    rate_hz : float
        Controller sample rate of the nonlinear simulation [Hz].
    linear_dominant, linear_least_squares, linear_log_decrement : SecondOrderFit or None
        Eq. (3.10) fits of the linearised channel (exact pair; fits of its impulse response).
    nonlinear_least_squares, nonlinear_log_decrement : SecondOrderFit or None
        Fits of the nonlinear sampled loop's output after one shot, per unit of the shot's
        channel impulse (so ``gain`` compares with the linear one); None until checked.
    shot_impulse : float or None
        Impulse the shot delivers to the channel input [input unit * s]; None until checked.
    record_s : float
        Response record the nonlinear check simulates after the shot [s]: the linear fits'
        record, at most :data:`MAX_RECORD`.
    notes : tuple of str
        Why a fit is missing.
    """

    gains: Mapping[str, float]
    channel: tuple[str, str]
    rate_hz: float
    linear_dominant: SecondOrderFit | None
    linear_least_squares: SecondOrderFit | None
    linear_log_decrement: SecondOrderFit | None
    nonlinear_least_squares: SecondOrderFit | None = None
    nonlinear_log_decrement: SecondOrderFit | None = None
    shot_impulse: float | None = None
    record_s: float = MAX_RECORD
    notes: tuple[str, ...] = ()

    def as_dict(self) -> dict[str, Any]:
        """Plain data; missing fits are ``None``."""
        return {"gains": dict(self.gains), "channel": list(self.channel),
                "rate_hz": self.rate_hz, "shot_impulse": self.shot_impulse,
                "notes": list(self.notes),
                **{name: _fit_dict(getattr(self, name)) for name in (
                    "linear_dominant", "linear_least_squares", "linear_log_decrement",
                    "nonlinear_least_squares", "nonlinear_log_decrement")}}


def confirm(model: PlantModel, op: OperatingPoint, gains: Mapping[str, float], *,
            channel: tuple[str, str] = ("tau", "theta"), rate_hz: float = 250.0
            ) -> Confirmation:
    """Check the damping of ``gains`` on the linearised channel.

    The closed-loop channel's exact dominant pair, and least-squares and
    logarithmic-decrement fits of its impulse response (as
    :func:`recoilctl.linearize.second_order`, but also for a first-order dominated channel,
    which has no pair) over :func:`recoilctl.design.analogy.grid.record_lengths` at 10 samples per
    time constant of the fastest pole
    (``time_grid``'s record grows without bound as :math:`\\zeta \\to 1^-`).

    Parameters
    ----------
    model, op : PlantModel, OperatingPoint
        Plant and trim.
    gains : Mapping[str, float]
        Planar PID gains.
    channel : tuple of str
        ``(disturbance input, output state)``.
    rate_hz : float
        Controller sample rate [Hz] (of the nonlinear check that may follow).
    """
    controller = planar_pid(model, op, gains=gains, rate_hz=rate_hz)
    entry = transfer_matrix(linearize(model, op, controller=controller)).entry(*channel)
    fits, record, notes = _linear_fits(entry)
    return Confirmation(gains=MappingProxyType(dict(gains)), channel=tuple(channel),
                        rate_hz=float(rate_hz), linear_dominant=fits[0],
                        linear_least_squares=fits[1], linear_log_decrement=fits[2],
                        record_s=min(record, MAX_RECORD), notes=tuple(notes))


def _linear_fits(entry: TransferEntry) -> tuple[list[SecondOrderFit | None], float, list[str]]:
    """Dominant pair, least-squares and log-decrement fits of one channel, the record length
    [s] they used (``MAX_RECORD`` if none) and why any is missing."""
    fits: list[SecondOrderFit | None] = [None, None, None]
    notes = []
    try:
        fits[0] = dominant_pair(entry)
    except FitError as err:
        notes.append(f"linear: {err}")
    poles = entry.minimal.poles()
    if entry.minimal.is_zero or not poles.size or poles.real.max() >= 0.0:
        return fits, MAX_RECORD, notes
    # A first-order dominated channel has no pair but still a response to fit.
    wn, zeta = (np.nan, np.nan) if fits[0] is None else (fits[0].wn, fits[0].zeta)
    record = float(record_lengths(np.array(wn), np.array(zeta), np.array(-poles.real.max())))
    n = int(np.clip(np.ceil(record * 10.0 * np.abs(poles).max()) + 1, 1001, MAX_SAMPLES))
    t, y = impulse(entry, np.linspace(0.0, record, n))
    fits[1:] = [fit_least_squares(t, y), fit_log_decrement(t, y)]
    if fits[2] is None:
        notes.append("linear: no decaying oscillation for the logarithmic decrement")
    return fits, record, notes


@dataclass(frozen=True)
class TuningResult:
    """Thesis §3.2 steps 1-6 and the confirmation of the chosen gains.

    Parameters
    ----------
    sweep : AnalogySweep
        Steps 1-3.
    relationship : Relationship
        Step 4.
    choice : GainChoice
        Steps 5-6, on the swept loop.
    gains : Mapping[str, float]
        The full controller: the base gains with the chosen ``kp_theta``, ``kd_theta``
        (differs from ``choice.gains`` when loops were opened for the sweep).
    open_loops : tuple of str
        Axes whose gains were zeroed for steps 1-4.
    confirmation : Confirmation
        The check of ``gains``.
    """

    sweep: AnalogySweep
    relationship: Relationship
    choice: GainChoice
    gains: Mapping[str, float]
    open_loops: tuple[str, ...]
    confirmation: Confirmation

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready: grids, Fig. 3.16/3.17 tables, relationship, gains, confirmation."""
        s = self.sweep
        method = self.relationship.method
        return {"plant": s.plant, "channel": [s.input.name, s.output.name],
                "open_loops": list(self.open_loops), "base_gains": dict(s.base_gains),
                "grid": {"kp_theta": s.kp_values.tolist(), "kd_theta": s.kd_values.tolist(),
                         "units": s.units(), "stable": s.stable.tolist(),
                         "loop_stable": s.loop_stable.tolist()},
                "tables": {"zeta": {m: s.table_zeta(method=m) for m in ("thesis", "exact")},
                           "wd": {m: s.table_wd(method=m) for m in ("thesis", "exact")},
                           **{q: {method: s.table(q, method=method)}
                              for q in ("k_eq", "c_eq", "i_eq")}},
                "relationship": self.relationship.as_dict(), "choice": self.choice.as_dict(),
                "gains": dict(self.gains), "confirmation": self.confirmation.as_dict()}


def tune(model: PlantModel, op: OperatingPoint, *, base_gains: Mapping[str, float],
         kp_values: Sequence[float], kd_values: Sequence[float], zeta: float = 1.0,
         wn: float | None = None, k_eq: float | None = None,
         channel: tuple[str, str] = ("tau", "theta"), method: str = "exact",
         open_loops: tuple[str, ...] = (), rate_hz: float = 250.0) -> TuningResult:
    """Thesis §3.2 steps 1-6: sweep, relationship, critical damping, gains, linear confirmation.

    Parameters
    ----------
    model, op, base_gains, kp_values, kd_values, channel
        As :func:`recoilctl.design.analogy.grid.sweep`.
    zeta, wn, k_eq
        As :func:`pick_gains`.
    method : str
        As :func:`fit_relationship`.
    open_loops : tuple of str
        Axes (``"x"``, ``"y"``) whose gains are zeroed for steps 1-4, e.g. ``("x",)`` to tune
        the attitude loop alone (the x loop otherwise supplies the channel's dominant pair);
        the chosen gains then go into the full ``base_gains`` for the confirmation.
    rate_hz
        As :func:`confirm`.

    Raises
    ------
    TuningError
        If the relationship cannot be fitted or gives no positive gains.
    """
    unknown = set(open_loops) - {"x", "y"}
    if unknown:
        raise TuningError(f"open_loops: unknown axes {sorted(unknown)} (expected x, y)")
    swept = {k: 0.0 if k.split("_", 1)[1] in open_loops else v for k, v in base_gains.items()}
    result = sweep(model, op, base_gains=swept, kp_values=kp_values, kd_values=kd_values,
                   channel=channel)
    rel = fit_relationship(result, method=method)
    choice = pick_gains(rel, zeta=zeta, wn=wn, k_eq=k_eq)
    gains = MappingProxyType({**base_gains, "kp_theta": choice.gains["kp_theta"],
                              "kd_theta": choice.gains["kd_theta"]})
    check = confirm(model, op, gains, channel=channel, rate_hz=rate_hz)
    return TuningResult(sweep=result, relationship=rel, choice=choice, gains=gains,
                        open_loops=tuple(open_loops), confirmation=check)
