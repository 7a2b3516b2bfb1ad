"""The analogy-tuned gains checked on the nonlinear model (thesis §3.2, step 6's confirmation).

:func:`recoilctl.design.analogy.tuning.tune` checks the chosen gains on the linearised channel; here
one shot of the study's own launcher is simulated on the nonlinear sampled loop and
Eq. (3.10) is fitted to the response, so the damping the analogy promised is measured where
it matters.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from recoilctl.design.laws.pid import planar_pid
from recoilctl.design.analogy.linear_confirmation import Confirmation
from recoilctl.design.analogy.tuning import TuningResult
from recoilctl.linearize.second_order import SecondOrderFit, fit_least_squares, fit_log_decrement
from recoilctl.ocp.plants.model import PlantModel
from recoilctl.ocp.recoil.pulse import Pulse
from recoilctl.ocp.plants.signals import index_of
from recoilctl.ocp.plants.trim import OperatingPoint
from recoilctl.validate.scenario import Scenario
from recoilctl.validate.simulate import simulate

OUTPUT_POINTS = 4000
"""Output samples over the record."""


@dataclass(frozen=True)
class NonlinearCheck:
    """What one shot on the nonlinear sampled loop adds to a linear confirmation
    (:func:`check_nonlinear`).

    Parameters
    ----------
    least_squares, log_decrement : SecondOrderFit or None
        Eq. (3.10) fitted to the response by least squares and by logarithmic decrement
        (None where the response allows no fit).
    shot_impulse : float
        The channel impulse of the shot [the channel input's unit times s].
    notes : tuple of str
        What the check found besides the fits.
    """

    least_squares: SecondOrderFit | None
    log_decrement: SecondOrderFit | None
    shot_impulse: float
    notes: tuple[str, ...] = ()


def check_nonlinear(model: PlantModel, op: OperatingPoint, linear: Confirmation, *,
                    pulse: Pulse, recoil_input: np.ndarray) -> NonlinearCheck:
    """The fits of the nonlinear sampled loop after one shot, for ``linear``'s gains.

    One shot at ``t = 0`` through :func:`recoilctl.validate.simulate.simulate` (the planar
    PID of ``linear.gains`` at ``linear.rate_hz``, actuator limits), the shot reduced to the
    channel the gain grid analysed (only the channel input's entry of ``recoil_input``: for
    ``planar3dof`` the pure torque :math:`Q R(t)`); then Eq. (3.10) fitted by least squares
    and by logarithmic decrement to the output's deviation from trim after the pulse, per
    unit of the channel impulse and timed from the pulse's midpoint (an impulse to within a
    fraction of a millisecond), over ``linear.record_s``.

    Parameters
    ----------
    model, op : PlantModel, OperatingPoint
        Plant and trim.
    linear : Confirmation
        The linear check (:func:`recoilctl.design.analogy.linear_confirmation.confirm`).
    pulse : Pulse
        The launcher's recoil pulse [N over s].
    recoil_input : numpy.ndarray
        Disturbance per newton of recoil (:func:`recoilctl.ocp.recoil.mount.recoil_input`).
    """
    channel = linear.channel
    j = index_of(model.disturbances, channel[0])
    recoil = np.zeros(model.nd)
    recoil[j] = np.asarray(recoil_input, dtype=float)[j]
    shot = float(recoil[j]) * pulse.impulse
    if shot == 0.0:
        return NonlinearCheck(None, None, shot,
                              (f"nonlinear: the shot gives no {channel[0]} impulse",))
    controller = planar_pid(model, op, gains=linear.gains, rate_hz=linear.rate_hz)
    record = linear.record_s
    scenario = Scenario(t_end=pulse.duration + record, output_dt=record / OUTPUT_POINTS,
                        x0=op.x, pulse=pulse, recoil_input=recoil, shots=(0.0,))
    traj = simulate(model, controller, scenario)
    if traj.info["diverged"] is not None:
        return NonlinearCheck(None, None, shot,
                              (f"nonlinear: diverged at t = {traj.info['diverged']:.4g} s",))
    after = traj.t >= pulse.duration
    y = (traj.state(channel[1])[after] - op.x[model.state_index(channel[1])]) / shot
    t = traj.t[after] - 0.5 * pulse.duration
    decrement = fit_log_decrement(t, y)
    return NonlinearCheck(fit_least_squares(t, y), decrement, shot, () if decrement else (
        "nonlinear: no decaying oscillation for the logarithmic decrement",))


def with_check(linear: Confirmation, check: NonlinearCheck) -> Confirmation:
    """``linear`` with the nonlinear ``check``'s fits, impulse and notes added."""
    return dataclasses.replace(linear, nonlinear_least_squares=check.least_squares,
                               nonlinear_log_decrement=check.log_decrement,
                               shot_impulse=check.shot_impulse,
                               notes=linear.notes + check.notes)


def confirm_nonlinear(model: PlantModel, op: OperatingPoint, linear: Confirmation, *,
                      pulse: Pulse, recoil_input: np.ndarray) -> Confirmation:
    """``linear`` with the fits of the nonlinear sampled loop after one shot added
    (:func:`check_nonlinear`)."""
    return with_check(linear, check_nonlinear(model, op, linear, pulse=pulse,
                                              recoil_input=recoil_input))


def tuning_with_check(result: TuningResult, check: NonlinearCheck) -> TuningResult:
    """The tuning ``result`` with the nonlinear ``check`` added to its confirmation."""
    return dataclasses.replace(result, confirmation=with_check(result.confirmation, check))


def confirm_tuning(model: PlantModel, op: OperatingPoint, result: TuningResult, *,
                   pulse: Pulse, recoil_input: np.ndarray) -> TuningResult:
    """The tuning ``result`` with its confirmation checked on the nonlinear model."""
    return tuning_with_check(result, check_nonlinear(model, op, result.confirmation,
                                                     pulse=pulse, recoil_input=recoil_input))
