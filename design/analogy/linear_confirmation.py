"""The tuned gains checked on the linearised channel: its exact dominant pair and the
least-squares and logarithmic-decrement fits of its impulse response. The check on the
nonlinear model is validation's (:func:`recoilctl.validate.confirm.confirm_nonlinear`)."""

from __future__ import annotations

from dataclasses import dataclass
from types import MappingProxyType
from typing import Any, Mapping

import numpy as np

from recoilctl.design.analogy.impulse_records import record_lengths
from recoilctl.design.laws.pid import planar_pid
from recoilctl.linearize.linear_model import linearize
from recoilctl.linearize.second_order import (MAX_SAMPLES, FitError, SecondOrderFit, dominant_pair,
                                              fit_least_squares, fit_log_decrement)
from recoilctl.linearize.transfer import TransferEntry, impulse, transfer_matrix
from recoilctl.ocp.plants.model import PlantModel
from recoilctl.ocp.plants.trim import OperatingPoint

MAX_RECORD = 10.0
"""Longest response record the confirmation fits [s]."""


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
    which has no pair) over
    :func:`recoilctl.design.analogy.impulse_records.record_lengths` at 10 samples per time
    constant of the fastest pole (``time_grid``'s record grows without bound as
    :math:`\\zeta \\to 1^-`).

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
