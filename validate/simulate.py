"""Nonlinear closed-loop simulation of a sampled controller through recoil pulses.

The controller runs at :math:`t_k = k / f_s` and its command is held (zero-order hold) until
:math:`t_{k+1}`; the plant is the nonlinear CasADi model, integrated by SUNDIALS CVODES
through ``casadi.integrator``. A recoil pulse lasts well under a millisecond while a sample
lasts milliseconds, so the time line is cut at every sample, output time, sensor reading and at
each pulse's start, end and interior breakpoints, and inside a pulse the step is bounded by a
fiftieth of the segment: the integrator never steps over the kick.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from recoilctl.design.controller import Controller
from recoilctl.ocp.model import PlantModel
from recoilctl.ocp.recoil import Pulse
from recoilctl.ocp.signals import index_of
from recoilctl.validate.scenario import Scenario, ShotEvent
from recoilctl.validate.trajectory import Trajectory

ATTITUDE_LIMIT = np.pi / 2
_STEPS_PER_PULSE = 50
_RESOLUTION = 12  # time line rounded to 1e-12 s so that coinciding cuts merge


class SimulationError(RuntimeError):
    """The integrator failed (not a divergence of the closed loop, which is reported)."""


def _grid(t_end: float, dt: float) -> np.ndarray:
    n = int(np.floor(t_end / dt + 1e-9))
    return np.arange(n + 1) * dt


def _integrators(model: PlantModel, pulse: Pulse, b: np.ndarray, rtol: float, atol: float
                 ) -> tuple[ca.Function, ca.Function]:
    """Segment integrators on normalised time: ``x(1)`` from ``x(0)``, ``[u, t0, h, fired, on]``.

    The second bounds the step to a fiftieth of the segment, for segments inside a pulse.
    """
    x = ca.MX.sym("x", model.nx)
    u = ca.MX.sym("u", model.nu)
    seg = ca.MX.sym("seg", 4)  # segment start [s], length [s], pulse start [s], pulse on
    s = ca.MX.sym("s")
    t = seg[0] + s * seg[1]
    force = seg[3] * pulse.casadi_force(t - seg[2])
    dae = {"x": x, "u": ca.vertcat(u, seg), "t": s,
           "ode": seg[1] * model.f(x, u, ca.DM(b) * force, model.p)}
    opts = {"reltol": rtol, "abstol": atol, "max_num_steps": 100000}
    free = ca.integrator("segment", "cvodes", dae, 0.0, 1.0, opts)
    bounded = ca.integrator("pulse_segment", "cvodes", dae, 0.0, 1.0,
                            dict(opts, max_step_size=1.0 / _STEPS_PER_PULSE))
    return free, bounded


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
        Sampled at ``scenario.output_dt``. If the attitude passes 90 degrees or the state
        becomes non-finite, the simulation stops there and ``info["diverged"]`` gives the time.
    """
    if controller.states != model.states or controller.controls != model.controls:
        raise ValueError(f"controller {controller.kind} was not designed for {model.name}")
    for name in scenario.sensor_noise:
        index_of(model.states, name)
    events = scenario.shot_events()
    b = np.asarray(scenario.recoil_input, dtype=float)
    pulse = scenario.pulse
    free, bounded = _integrators(model, pulse, b, rtol, atol)

    t_end = scenario.t_end
    samples = np.round(_grid(t_end, 1.0 / controller.rate_hz), _RESOLUTION)
    outputs = np.round(_grid(t_end, scenario.output_dt), _RESOLUTION)
    readings = np.round(samples - scenario.sensor_delay, _RESOLUTION)
    breaks = np.round([ev.fired + tb for ev in events for tb in pulse.breakpoints()],
                      _RESOLUTION)
    line = np.unique(np.concatenate([samples, outputs, readings[readings > 0], breaks,
                                     [t_end]]))
    line = line[(line >= 0.0) & (line <= t_end)]
    is_sample = np.isin(line, samples)
    is_output = np.isin(line, outputs)
    where = {t: i for i, t in enumerate(line)}

    def active(a: float, c: float) -> ShotEvent | None:
        for ev in events:
            if ev.fired - 1e-12 <= a and c <= ev.end + 1e-12:
                return ev
        return None

    def recoil(t: float) -> np.ndarray:
        return b * sum(float(pulse.force(t - ev.fired)) for ev in events)

    attitude = [i for i, sig in enumerate(model.states) if sig.name in ("theta", "phi")]
    noise = np.array([scenario.sensor_noise.get(sig.name, 0.0) for sig in model.states])
    rng = np.random.default_rng([scenario.seed, 2])
    states = np.empty((len(line), model.nx))
    states[0] = np.asarray(scenario.x0, dtype=float)
    controller.reset()
    u = np.asarray(model.u_nominal, dtype=float)
    clipped, attitude_cmd = False, np.zeros(len(controller.attitude_states))
    rows: list[tuple[float, np.ndarray, np.ndarray, np.ndarray, bool, np.ndarray]] = []
    diverged = None
    last = len(line) - 1
    for i, a in enumerate(line):
        if is_sample[i]:
            reading = round(a - scenario.sensor_delay, _RESOLUTION)
            measured = states[where[reading]] if reading > 0 else states[0]
            measured = measured + noise * rng.standard_normal(model.nx)
            attitude_cmd = controller.attitude_command(measured, controller.internal)
            command = np.asarray(controller(float(a), measured), dtype=float)
            u = np.clip(command, model.u_min, model.u_max)
            clipped = bool(np.any(u != command))
        if is_output[i]:
            rows.append((float(a), states[i], u, recoil(a), clipped, attitude_cmd))
        if i == last:
            break
        c = line[i + 1]
        ev = active(a, c)
        integrator = bounded if ev is not None else free
        seg = [a, c - a, ev.fired if ev is not None else 0.0, 1.0 if ev is not None else 0.0]
        try:
            xf = integrator(x0=states[i], u=np.concatenate([u, seg]))["xf"]
        except RuntimeError as err:
            raise SimulationError(f"integration failed at t = {a:.6g} s: {err}") from None
        states[i + 1] = np.asarray(xf).ravel()
        if (not np.all(np.isfinite(states[i + 1]))
                or np.any(np.abs(states[i + 1][attitude]) > ATTITUDE_LIMIT)):
            diverged = float(c)
            rows.append((float(c), states[i + 1], u, recoil(c), clipped, attitude_cmd))
            break
    t, x, us, d, sat, att = (np.asarray(col) for col in zip(*rows))
    info = {"plant": model.name, "controller": controller.kind,
            "rate_hz": controller.rate_hz, "diverged": diverged}
    return Trajectory(t=t, x=x.reshape(-1, model.nx), u=us.reshape(-1, model.nu),
                      d=d.reshape(-1, model.nd), states=model.states, controls=model.controls,
                      disturbances=model.disturbances, shots=events,
                      saturated=sat.astype(bool), attitude_states=controller.attitude_states,
                      attitude_command=att.reshape(-1, len(controller.attitude_states)),
                      info=info)
