"""The batch simulator: many worlds of one plant and one design, stepped together.

A campaign runs one design through thousands of *worlds*: the same plant structure with its
own true parameters, launcher, timing and sensors (:class:`World`). The CVODES simulation of
:mod:`recoilctl.validate.simulate` stays the reference; this simulator agrees with it (see the
tests) at a fraction of the cost:

* The plant is integrated by classical RK4 at the output spacing :math:`h` (``output_dt``),
  :math:`M = 1/(f_s h)` steps per controller sample, the command held over the sample.
* A substep :math:`[a, b]` that a recoil pulse :math:`[t_f, t_f + T]` overlaps is split at
  :math:`s_1 = \\mathrm{clip}(t_f, a, b)` and :math:`s_2 = \\mathrm{clip}(t_f + T, a, b)`, with
  one RK4 step on each side and ``pulse_steps`` across :math:`[s_1, s_2]`: the pulse is
  resolved whatever its start, a sample boundary included.
* A design whose sample is closed-form (:meth:`Controller.sampled
  <recoilctl.design.controller.Controller.sampled>`: PID, PD, state feedback) is stepped for
  every world at once, plant and law in one compiled function per sample
  (:mod:`recoilctl.validate.compiled_plant`); any other design (the MPC: a QP per step) runs its own
  :meth:`~recoilctl.design.controller.Controller.step` per world and sample, with the plant
  compiled.
* Measurements are the state at :math:`t_k - \\delta` (the sensor delay, a multiple of
  :math:`h`) plus the world's seeded noise, the angles through the attitude estimator, all
  from :mod:`recoilctl.validate.sensing` as in the reference, so a world with noise sees the
  same noise in both simulators.

Each sample is the reference's (:class:`recoilctl.validate.sampling.Sampler`: reading,
estimator, law, clip to the actuator limits), for every world at once where the design is
closed-form; a world whose aim or attitude passes 90 degrees (or whose state stops being
finite) diverges as in the reference (:func:`~recoilctl.validate.sampling.within_limits`):
its trajectory ends there. Its recoil disturbance is the reference's
(:mod:`recoilctl.validate.disturbance`).
"""

from __future__ import annotations

import dataclasses
import functools
import threading
from dataclasses import dataclass
from typing import Sequence

import casadi as ca
import numpy as np

from recoilctl.design.controller import Controller
from recoilctl.ocp.plants.model import PlantModel
from recoilctl.ocp.recoil.pulse import Pulse
from recoilctl.validate.compiled_plant import CompiledFunction
from recoilctl.validate.disturbance import Shape, force, recoil, unit_pulse
from recoilctl.validate.rollout import CHUNK, chunk_of, rollout
from recoilctl.validate.sampling import Sampler, design_law, limits, reading_time, within_limits
from recoilctl.validate.scenario import Scenario, ShotEvent
from recoilctl.validate.sensing import Draws, Sensing, draws, noisy_angles, sensing
from recoilctl.validate.trajectory import Trajectory

PULSE_STEPS = 16
"""RK4 steps across the part of a pulse inside one substep."""
_FAR = -1e9
"""Pulse start [s] of a world with no pulse in the current sample: its split is empty."""
_RESOLUTION = 9


class BatchError(ValueError):
    """The worlds cannot be simulated together (the message says what differs)."""


@dataclass(frozen=True)
class World:
    """One world: the true plant's parameters and what it meets.

    Parameters
    ----------
    p : numpy.ndarray
        The true plant's parameter vector, in :attr:`PlantModel.p
        <recoilctl.ocp.plants.model.PlantModel.p>`'s layout.
    scenario : Scenario
        Its start (the true plant's trim), launcher pulse and recoil input, shots, trigger
        jitter, sensor noise and delay, and seed.
    """

    p: np.ndarray
    scenario: Scenario


def _steps(model: PlantModel, shape: Shape | None, m: int, h: float, *, pulse_steps: int
           ) -> tuple[ca.Function, ca.Function]:
    """One sample's plant integration ``(x, u, t0, p, b, shot) -> x at its m substeps``,
    without and with the pulse split (module docstring); ``shot = (t_f, T, I)``.

    The force is the pulse ``shape`` with unit impulse on a unit duration, scaled by each
    world's own impulse and duration: the steps are not built on the first world's pulse, so
    that a world's trajectory does not depend on which world comes first in its batch.

    The plain sample's four RK4 steps are inlined (fast); in the split sample, which runs
    only where a pulse falls, the RK4 step is one function called per step, which keeps the
    compiled code small.
    """
    nd = model.nd
    x, u = ca.SX.sym("x", model.nx), ca.SX.sym("u", model.nu)
    p, b = ca.SX.sym("p", len(model.p)), ca.SX.sym("b", nd)
    t, step, shot = ca.SX.sym("t"), ca.SX.sym("step"), ca.SX.sym("shot", 3)

    unit = unit_pulse(shape) if shape is not None else None

    def rhs(xv: ca.SX, tv: ca.SX) -> ca.SX:
        if unit is None:
            return model.f(xv, u, ca.SX.zeros(nd), p)
        return model.f(xv, u, b * (shot[2] / shot[1] * force(unit, (tv - shot[0]) / shot[1])),
                       p)

    k1 = rhs(x, t)
    k2 = rhs(x + step / 2 * k1, t + step / 2)
    k3 = rhs(x + step / 2 * k2, t + step / 2)
    k4 = rhs(x + step * k3, t + step)
    rk4 = ca.Function("rc_rk4", [x, u, t, step, p, b, shot],
                      [x + step / 6 * (k1 + 2 * k2 + 2 * k3 + k4)])
    xm, um, t0 = ca.MX.sym("x", model.nx), ca.MX.sym("u", model.nu), ca.MX.sym("t0")
    pm, bm, sm = ca.MX.sym("p", len(model.p)), ca.MX.sym("b", nd), ca.MX.sym("shot", 3)
    quiet = ca.vertcat(_FAR, 1.0, 0.0)  # no force: the plain substeps and the pulse's sides
    xs, xk = [], x
    for j in range(m):
        xk = rk4(xk, u, t + j * h, h, p, b, ca.DM([_FAR, 1.0, 0.0]))
        xs.append(xk)
    free = ca.Function("rc_sample_free", [x, u, t, p, b, shot], [ca.horzcat(*xs)])
    xs, xk = [], xm
    for j in range(m):
        a, c = t0 + j * h, t0 + (j + 1) * h
        s1 = ca.fmin(ca.fmax(sm[0], a), c)
        s2 = ca.fmin(ca.fmax(sm[0] + sm[1], a), c)
        xk = rk4(xk, um, a, s1 - a, pm, bm, quiet)
        inner = (s2 - s1) / pulse_steps
        for q in range(pulse_steps):
            xk = rk4(xk, um, s1 + q * inner, inner, pm, bm, sm)
        xk = rk4(xk, um, s2, c - s2, pm, bm, quiet)
        xs.append(xk)
    # A world with no pulse in this sample takes the plain steps, bit for bit, so that its
    # result does not depend on the other worlds of its batch.
    split = ca.Function("rc_sample_pulse", [xm, um, t0, pm, bm, sm], [
        ca.if_else(sm[2] > 0, ca.horzcat(*xs), free(xm, um, t0, pm, bm, sm))])
    return free, split


class _Plant:
    """A plant compared by identity (its arrays and CasADi functions do not hash)."""

    def __init__(self, model: PlantModel):
        self.model = model

    def __hash__(self) -> int:
        return id(self.model)

    def __eq__(self, other: object) -> bool:
        return isinstance(other, _Plant) and other.model is self.model


@functools.lru_cache(maxsize=8)
def _compiled_steps(plant: _Plant, shape: Shape | None, m: int, h: float, pulse_steps: int,
                    worlds: int | None, thread: int
                    ) -> tuple[ca.Function, CompiledFunction, CompiledFunction]:
    """The plain sample's steps, and both compiled (for ``worlds`` worlds at once; None: one,
    unmapped), made once per plant, pulse shape, grid and ``thread``.

    Building and compiling them takes about 35 ms, half a one-world PID burst, and the
    firing-rate search flies one burst after another. Each thread has its own: a compiled
    function's argument buffers are its own.
    """
    free, split = _steps(plant.model, shape, m, h, pulse_steps=pulse_steps)
    if worlds is None:
        return free, CompiledFunction(free), CompiledFunction(split)
    return free, CompiledFunction(free.map(worlds)), CompiledFunction(split.map(worlds))


class _Batch:
    """The compiled pieces of one batch: plant steps and (closed form) the design's sample."""

    def __init__(self, model: PlantModel, controller: Controller, pulse: Pulse | None, m: int,
                 h: float, n: int, pulse_steps: int):
        law = controller.sampled()
        self.free, *steps = _compiled_steps(
            _Plant(model), pulse.unit() if pulse is not None else None, m, h, pulse_steps,
            None if law is None else n, threading.get_ident())
        self.steps = tuple(steps)
        self.law = None
        if law is not None:
            x, z = ca.SX.sym("x", model.nx), ca.SX.sym("z", law.size1_in(1))
            self.law = CompiledFunction(ca.Function("rc_law", [x, z], list(law(x, z))).map(n))


def _check(model: PlantModel, controller: Controller, worlds: Sequence[World]
           ) -> tuple[int, float]:
    """Substeps per sample and the output spacing [s] every world shares."""
    if not worlds:
        raise BatchError("no worlds to simulate")
    if controller.states != model.states or controller.controls != model.controls:
        raise BatchError(f"controller {controller.kind} was not designed for {model.name}")
    first = worlds[0].scenario
    for w in worlds:
        sc = w.scenario
        if (sc.t_end, sc.output_dt, sc.sensor_delay) != (first.t_end, first.output_dt,
                                                        first.sensor_delay):
            raise BatchError("every world needs the same t_end, output_dt and sensor_delay")
        if (sc.pulse is None) != (first.pulse is None) or (
                sc.pulse is not None and sc.pulse.unit() != first.pulse.unit()):
            raise BatchError("every world's pulse must be the same shape (only its impulse "
                             "and duration may differ)")
        if len(w.p) != len(model.p):
            raise BatchError(f"a world's parameter vector has {len(w.p)} values, "
                             f"{model.name} {len(model.p)}")
    h, dt = first.output_dt, 1.0 / controller.rate_hz
    m = round(dt / h)
    checks = {"the controller's sample period": dt, "t_end": first.t_end,
              "sensor_delay": first.sensor_delay}
    for what, value in checks.items():
        if abs(value / h - round(value / h)) > 1e-6:
            raise BatchError(f"the batch simulator needs {what} ({value:g} s) to be a multiple "
                             f"of output_dt ({h:g} s)")
    if m < 1 or abs(first.t_end / dt - round(first.t_end / dt)) > 1e-6:
        raise BatchError(f"the batch simulator needs t_end ({first.t_end:g} s) to be a "
                         f"multiple of the controller's sample period ({dt:g} s)")
    return m, h


def simulate_batch(model: PlantModel, controller: Controller, worlds: Sequence[World], *,
                   pulse_steps: int = PULSE_STEPS) -> list[Trajectory]:
    """Every world's closed-loop response (module docstring), in world order.

    Parameters
    ----------
    model : PlantModel
        The plant's structure (each world brings its own parameters).
    controller : Controller
        The design, built on the nominal plant; reset for each world.
    worlds : sequence of World
        Sharing ``t_end``, ``output_dt``, ``sensor_delay`` and the pulse's shape.
    pulse_steps : int
        RK4 steps across a pulse within one substep.

    Raises
    ------
    BatchError
        When the worlds differ in what they must share, or the time grid does not fit
        (``output_dt`` must divide the sample period, and the period ``t_end`` and the delay).
    """
    m, h = _check(model, controller, worlds)
    first = worlds[0].scenario
    n = len(worlds)
    k_end = round(first.t_end * controller.rate_hz)
    t = np.round(np.arange(k_end * m + 1) * h, _RESOLUTION)
    # each sample's (delayed) reading on the grid: a multiple of h (_check)
    read = np.round(reading_time(t[::m], first.sensor_delay) / h).astype(int)
    batch = _Batch(model, controller, first.pulse, m, h, n, pulse_steps)
    events = [w.scenario.shot_events() for w in worlds]
    shots, split = _shot_table(events, k_end, 1.0 / controller.rate_hz)
    p = np.stack([np.asarray(w.p, dtype=float) for w in worlds])
    b = np.stack([np.asarray(w.scenario.recoil_input, dtype=float) for w in worlds])
    # World-major: each world's trajectory is one contiguous block.
    x = np.empty((n, len(t), model.nx))
    x[:, 0] = np.stack([np.asarray(w.scenario.x0, dtype=float) for w in worlds])
    estimated = sorted(set().union(*(noisy_angles(model, w.scenario) for w in worlds)))
    sensors = [sensing(model, w.scenario, controller.rate_hz, estimated) for w in worlds]
    noise = [draws(s, w.scenario.seed, k_end + 1) for s, w in zip(sensors, worlds)]
    u = np.empty((n, len(t), model.nu))
    att = np.empty((n, len(t), len(controller.attitude_states)))
    clipped = np.zeros((n, len(t)), dtype=bool)
    with np.errstate(all="ignore"):  # diverging worlds overflow; they are cut off below
        if batch.law is not None:
            law = _Law(batch.law, np.tile(controller.initial_internal(), (n, 1)))
            every = dataclasses.replace(sensors[0], gain=np.stack([s.gain for s in sensors]))
            stacked = Draws(*(np.stack([getattr(d, f) for d in noise], axis=1)
                              for f in ("reading", "delta")), np.stack([d.initial for d in noise]))
            sampler = Sampler(law, every, stacked, u_min=model.u_min, u_max=model.u_max,
                              bound=limits(model, controller))
            undelayed = np.array_equal(read, np.arange(k_end + 1) * m)
            chain = (rollout(model, controller.sampled(), batch.free, angles=estimated,
                             quiet=ca.DM([_FAR, 1.0, 0.0]), worlds=n)
                     if undelayed and k_end > CHUNK else None)
            k = 0
            while k <= k_end:
                if chain is not None and 0 < k <= k_end - CHUNK and not split[k:k + CHUNK].any():
                    span = slice(k * m, (k + CHUNK) * m)
                    _, z, estimate, previous, steps, applied, a, off = chain(
                        x[:, k * m], law.z, sampler.estimate, sampler.previous,
                        np.tile(t[span][::m], n), p, b, every.gain,
                        chunk_of(stacked.reading, k), chunk_of(stacked.delta, k))
                    x[:, k * m + 1:(k + CHUNK) * m + 1] = steps.reshape(n, CHUNK * m, model.nx)
                    u[:, span] = np.repeat(applied.reshape(n, CHUNK, model.nu), m, axis=1)
                    att[:, span] = np.repeat(a.reshape(n, CHUNK, att.shape[2]), m, axis=1)
                    clipped[:, span] = np.repeat(off.reshape(n, CHUNK) > 0, m, axis=1)
                    law.z = z.reshape(n, -1)
                    sampler.resume(k + CHUNK, previous=previous.reshape(n, -1),
                                   estimate=estimate.reshape(n, -1))
                    k += CHUNK
                    continue
                sample = sampler(t[k * m], x[:, read[k]])
                span = slice(k * m, k * m + m)
                u[:, span], att[:, span] = sample.applied[:, None], sample.attitude[:, None]
                clipped[:, span] = sample.clipped[:, None]
                if k < k_end:
                    x[:, k * m + 1:(k + 1) * m + 1] = batch.steps[int(split[k])](
                        x[:, k * m], sample.applied, np.full(n, t[k * m]), p, b,
                        shots[k])[0].reshape(n, m, model.nx)
                k += 1
        else:
            for i in range(n):
                _one(model, controller, batch, x[i], u[i], att[i], clipped[i], sensors[i],
                     noise[i], t, m, read, k_end, p[i], b[i], shots[:, i])
    return [_trajectory(model, controller, worlds[i], events[i], t, x[i], u[i], att[i],
                        clipped[i], b[i]) for i in range(n)]


class _Law:
    """A closed-form design's compiled sample of every world as a
    :data:`~recoilctl.validate.sampling.Law`, carrying the worlds' internal states ``z``."""

    def __init__(self, fn: CompiledFunction, z: np.ndarray):
        self.fn, self.z = fn, z

    def __call__(self, t: float, measured: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        n = len(self.z)
        cmd, z, attitude = self.fn(measured, self.z)
        self.z = z.reshape(n, -1)
        return cmd.reshape(n, -1), attitude.reshape(n, -1)


def _shot_table(events: Sequence[tuple[ShotEvent, ...]], k_end: int, dt: float
                ) -> tuple[np.ndarray, np.ndarray]:
    """Per sample and world the pulse ``(t_f, T, I)`` that overlaps the sample (a quiet one
    where none does), and whether any world's pulse falls in each sample."""
    shots = np.tile(np.array([_FAR, 1.0, 0.0]), (k_end, len(events), 1))
    for i, evs in enumerate(events):
        for ev in evs:
            first = max(int(np.floor(ev.fired / dt + 1e-9)), 0)
            last = min(int(np.ceil(ev.end / dt - 1e-9)), k_end)
            shots[first:last, i] = (ev.fired, ev.duration, ev.impulse)
    return shots, np.any(shots[:, :, 0] != _FAR, axis=1)


def _one(model: PlantModel, controller: Controller, batch: _Batch, x: np.ndarray,
         u: np.ndarray, att: np.ndarray, clipped: np.ndarray, sensors: Sensing, noise: Draws,
         t: np.ndarray, m: int, read: np.ndarray, k_end: int, p: np.ndarray, b: np.ndarray,
         shots: np.ndarray) -> None:
    """One world (its own rows of the arrays) with the design's own step per sample: a
    design without a closed form. Stops at divergence."""
    controller.reset()
    sampler = Sampler(design_law(controller), sensors, noise, u_min=model.u_min,
                      u_max=model.u_max, bound=limits(model, controller))
    for k in range(k_end + 1):
        sample = sampler(float(t[k * m]), x[read[k]])
        span = slice(k * m, k * m + m)
        u[span], att[span], clipped[span] = sample.applied, sample.attitude, bool(sample.clipped)
        if k == k_end:
            return
        quiet = shots[k, 0] == _FAR
        x[k * m + 1:(k + 1) * m + 1] = batch.steps[int(not quiet)](
            x[k * m], sample.applied, t[k * m:k * m + 1], p, b, shots[k])[0]
        if not within_limits(x[(k + 1) * m], sampler.bound):
            x[(k + 1) * m + 1:] = np.nan
            return


def _trajectory(model: PlantModel, controller: Controller, world: World,
                events: tuple[ShotEvent, ...], t: np.ndarray, x: np.ndarray, u: np.ndarray,
                att: np.ndarray, clipped: np.ndarray, b: np.ndarray) -> Trajectory:
    """One world's response, cut at its divergence as the reference cuts it."""
    bad = ~within_limits(x, limits(model, controller))
    diverged = None
    keep = len(t)
    if bad.any():
        keep = int(np.argmax(bad)) + 1
        diverged = float(t[keep - 1])
    info = {"plant": model.name, "controller": controller.kind,
            "rate_hz": controller.rate_hz, "diverged": diverged, "simulator": "batch"}
    return Trajectory(t=t[:keep], x=x[:keep], u=u[:keep],
                      d=recoil(world.scenario.pulse, events, b, t[:keep]),
                      states=model.states, controls=model.controls,
                      disturbances=model.disturbances, shots=events, saturated=clipped[:keep],
                      attitude_states=controller.attitude_states, attitude_command=att[:keep],
                      info=info, aim_states=model.aim)


def world_model(model: PlantModel, world: World) -> PlantModel:
    """The world's true plant as a model (the reference simulates this)."""
    return dataclasses.replace(model, p=np.asarray(world.p, dtype=float))
