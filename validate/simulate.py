"""Nonlinear closed-loop simulation of a sampled controller through recoil pulses.

The controller runs at :math:`t_k = k / f_s` and its command is held (zero-order hold) until
:math:`t_{k+1}`; the plant is the nonlinear CasADi model, integrated by SUNDIALS CVODES
through ``casadi.integrator`` with its Adams–Moulton method and fixed-point (functional)
iteration: over a sample the plants are not stiff, and at the same tolerances this is both
closer to a ``rtol = 1e-13`` reference and faster than BDF with Newton iteration (no
Jacobians). A recoil pulse lasts well under a millisecond while a sample
lasts milliseconds, so the integration restarts at every sample and at each pulse's start, end
and interior breakpoints, with the output times and sensor readings between them as points of
its output grid; inside a pulse every segment between two such points is integrated alone with
the step bounded by a fiftieth of it: the integrator never steps over the kick.

The controller's sample (reading, estimator, law, clip) and the divergence check are
:class:`~recoilctl.validate.sampling.Sampler`'s, the recoil force and the recorded disturbance
:mod:`recoilctl.validate.disturbance`'s: the batch simulator's, one definition for both.
"""

from __future__ import annotations

import re

import casadi as ca
import numpy as np

from recoilctl.design.controller import Controller
from recoilctl.design.evaluator import Evaluator
from recoilctl.base.interrupts import stop_if, watching
from recoilctl.ocp.plants.model import PlantModel
from recoilctl.ocp.recoil.pulse import Pulse
from recoilctl.ocp.plants.signals import index_of
from recoilctl.validate.disturbance import force, recoil
from recoilctl.validate.sampling import ATTITUDE_LIMIT, Sampler, design_law, limits, reading_time
from recoilctl.validate.scenario import Scenario, ShotEvent
from recoilctl.validate.sensing import draws, sensing
from recoilctl.validate.trajectory import Trajectory

__all__ = ["ATTITUDE_LIMIT", "SimulationError", "simulate"]

_STEPS_PER_PULSE = 50
_RESOLUTION = 12  # time line rounded to 1e-12 s so that coinciding cuts merge


class SimulationError(RuntimeError):
    """The integrator failed (not a divergence of the closed loop, which is reported)."""


def _grid(t_end: float, dt: float) -> np.ndarray:
    n = int(np.floor(t_end / dt + 1e-9))
    return np.arange(n + 1) * dt


class _Segments:
    """CVODES integrators on normalised time ``s`` in [0, 1]: ``x`` at the grid fractions of one
    segment from ``x(0)``, for the parameters ``p = [command, t0, h, fired, on]``.

    One integrator per distinct output grid (a sample period's regular outputs share one),
    and the pulse's, whose step is bounded to a fiftieth of its segment; without a pulse
    nothing fires and the recoil force is zero.
    """

    def __init__(self, model: PlantModel, pulse: Pulse | None, b: np.ndarray, rtol: float,
                 atol: float):
        x = ca.MX.sym("x", model.nx)
        u = ca.MX.sym("u", model.nu)
        seg = ca.MX.sym("seg", 4)  # segment start [s], length [s], pulse start [s], pulse on
        s = ca.MX.sym("s")
        t = seg[0] + s * seg[1]
        recoil_force = seg[3] * force(pulse, t - seg[2]) if pulse is not None else ca.MX(0)
        # Expanded to SX once, not by every integrator made (one per distinct output grid).
        ode = ca.Function("segment_ode", [x, u, seg, s], [
            seg[1] * model.f(x, u, ca.DM(b) * recoil_force, model.p)]).expand()
        xs, ps, ss = ca.SX.sym("x", model.nx), ca.SX.sym("p", model.nu + 4), ca.SX.sym("s")
        self._dae = {"x": xs, "p": ps, "t": ss,
                     "ode": ode(xs, ps[:model.nu], ps[model.nu:], ss)}
        # SUNDIALS and CasADi would print their own failure lines; a failure is reported as
        # SimulationError.
        self._opts = {"reltol": rtol, "abstol": atol, "max_num_steps": 100000,
                      "linear_multistep_method": "adams",
                      "nonlinear_solver_iteration": "functional",
                      "disable_internal_warnings": True, "show_eval_warnings": False}
        self._made: dict[tuple[tuple[float, ...], bool], Evaluator] = {}

    def __call__(self, grid: tuple[float, ...], in_pulse: bool, x0: np.ndarray,
                 p: np.ndarray) -> np.ndarray:
        """The states at ``grid`` (fractions ending in 1) from ``x0`` with parameters ``p``,
        ``(len(grid), nx)``; the integrator is made on the first call with this grid."""
        key = (grid, in_pulse)
        if key not in self._made:
            opts = dict(self._opts, max_step_size=1.0 / _STEPS_PER_PULSE) if in_pulse \
                else self._opts
            self._made[key] = Evaluator(ca.integrator("segment", "cvodes", self._dae, 0.0,
                                                      list(grid), opts))
        empty = np.zeros(0)
        xf = self._made[key](x0, empty, p, empty, empty, empty, empty)[0]
        return xf.reshape(len(grid), -1)


def _reason(err: BaseException) -> str:
    """CVODES's return flag in CasADi's error text (``CV_TOO_MUCH_WORK``, ...), else the text."""
    found = re.search(r'CVode returned "(\w+)"', str(err))
    return f"CVODES stopped with {found.group(1)}" if found else str(err)


def simulate(model: PlantModel, controller: Controller, scenario: Scenario, *,
             rtol: float = 1e-10, atol: float = 1e-12) -> Trajectory:
    """Simulate the sampled closed loop on the nonlinear model.

    Parameters
    ----------
    model : PlantModel
        Nonlinear plant; commands are clipped to ``model.u_min``/``u_max`` (the actuators'
        physical limits), whatever the controller asks.
    controller : Controller
        Any design; it is reset first and then called once per sample.
    scenario : Scenario
        Span, initial state, shots, trigger jitter, sensor noise and delay.
    rtol, atol : float
        Integrator tolerances.

    Returns
    -------
    Trajectory
        Sampled at ``scenario.output_dt``. If an aim or attitude angle passes 90 degrees or the
        state becomes non-finite, the simulation stops there and ``info["diverged"]`` gives the
        time.
    """
    if controller.states != model.states or controller.controls != model.controls:
        raise ValueError(f"controller {controller.kind} was not designed for {model.name}")
    for name in scenario.sensor_noise:
        index_of(model.states, name)
    events = scenario.shot_events()
    b = np.asarray(scenario.recoil_input, dtype=float)
    pulse = scenario.pulse
    segments = _Segments(model, pulse, b, rtol, atol)

    t_end = scenario.t_end
    samples = np.round(_grid(t_end, 1.0 / controller.rate_hz), _RESOLUTION)
    outputs = np.round(_grid(t_end, scenario.output_dt), _RESOLUTION)
    readings = np.round(reading_time(samples, scenario.sensor_delay), _RESOLUTION)
    breaks = np.round([ev.fired + tb for ev in events for tb in pulse.breakpoints()],
                      _RESOLUTION)
    line = np.unique(np.concatenate([samples, outputs, readings, breaks, [t_end]]))
    line = line[(line >= 0.0) & (line <= t_end)]
    is_sample = np.isin(line, samples)
    is_output = np.isin(line, outputs)
    # The integrator restarts at samples (a new command), at the pulses' breakpoints and at
    # the end; outputs and readings between them are points of its output grid.
    restart = np.flatnonzero(is_sample | np.isin(line, breaks))
    restart = np.union1d(restart, [0, len(line) - 1])
    # where each sample's (delayed) reading is on the line: the readings were put on it above
    read = np.zeros(len(line), dtype=int)
    read[is_sample] = np.searchsorted(line, readings)

    def active(a: float, c: float) -> ShotEvent | None:
        for ev in events:
            if ev.fired - 1e-12 <= a and c <= ev.end + 1e-12:
                return ev
        return None

    sensors = sensing(model, scenario, controller.rate_hz)
    sampler = Sampler(design_law(controller), sensors,
                      draws(sensors, scenario.seed, int(is_sample.sum())), u_min=model.u_min,
                      u_max=model.u_max, bound=limits(model, controller))
    states = np.empty((len(line), model.nx))
    states[0] = np.asarray(scenario.x0, dtype=float)
    controller.reset()
    u = np.asarray(model.u_nominal, dtype=float)
    clipped, attitude_cmd = False, np.zeros(len(controller.attitude_states))
    # per output row: its point of the line and what the controller held there
    rows: list[tuple[int, np.ndarray, bool, np.ndarray]] = []
    output_at = is_output.tolist()
    diverged = None

    def advance(i: int, j: int) -> None:
        """States at ``line[i+1..j]`` from ``states[i]``, holding ``u``."""
        a, c = line[i], line[j]
        ev = active(a, c)
        if ev is not None and j > i + 1:  # inside a pulse: one segment per point
            for k in range(i, j):
                advance(k, k + 1)
            return
        grid = tuple(((line[i + 1:j + 1] - a) / (c - a)).round(_RESOLUTION).tolist())
        seg = [a, c - a, ev.fired if ev is not None else 0.0, 1.0 if ev is not None else 0.0]
        try:
            states[i + 1:j + 1] = segments(grid, ev is not None, states[i],
                                           np.concatenate([u, seg]))
        except (RuntimeError, SystemError) as err:
            if interrupted():  # CasADi reports the user's Ctrl-C as a failed step
                raise KeyboardInterrupt from None
            raise SimulationError(f"integration failed at t = {a:.6g} s: {_reason(err)}") from None
        stop_if(interrupted)  # CVODES may recover from the step the interrupt failed

    def visit(i: int) -> None:
        """At a restart point: the controller's sample (if it is one), then the output."""
        nonlocal u, clipped, attitude_cmd
        if is_sample[i]:
            sample = sampler(float(line[i]), states[read[i]])
            if not np.isfinite(sample.command).all():
                raise SimulationError(f"{controller.kind} commanded {sample.command} at "
                                      f"t = {line[i]:.6g} s")
            u, clipped, attitude_cmd = sample.applied, bool(sample.clipped), sample.attitude
        if is_output[i]:
            rows.append((i, u, clipped, attitude_cmd))

    with watching() as interrupted:
        for i, j in zip(restart[:-1].tolist(), restart[1:].tolist()):
            visit(i)
            advance(i, j)
            failed = sampler.first_outside(states[i + 1:j + 1])
            failed = None if failed is None else i + 1 + failed
            rows.extend((k, u, clipped, attitude_cmd) for k in range(i + 1, j)
                        if output_at[k] and (failed is None or k < failed))
            if failed is not None:
                diverged = float(line[failed])
                rows.append((failed, u, clipped, attitude_cmd))
                break
        else:
            visit(len(line) - 1)
    at, us, sat, att = (np.asarray(col) for col in zip(*rows))
    t = line[at]
    info = {"plant": model.name, "controller": controller.kind,
            "rate_hz": controller.rate_hz, "diverged": diverged}
    return Trajectory(t=t, x=states[at], u=us.reshape(-1, model.nu),
                      d=recoil(pulse, events, b, t), states=model.states,
                      controls=model.controls, disturbances=model.disturbances, shots=events,
                      saturated=sat.astype(bool), attitude_states=controller.attitude_states,
                      attitude_command=att.reshape(-1, len(controller.attitude_states)),
                      info=info, aim_states=model.aim)
