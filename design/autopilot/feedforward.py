"""The recoil feed-forward as a profile a stock autopilot can play: the preview MPC's nominal
shot manoeuvre as normalised torque and collective thrust relative to the trigger instant.

The preview MPC (:mod:`recoilctl.design.mpc.mpc_design`) is run through one shot on the sampled
linear model about trim (zero-order hold at the cascade's rate loop, the pulse entering as its exact
per-sample forced response, :func:`recoilctl.design.mpc.preview.interval_disturbances`, the mean
pulse over the trigger jitter the MPC plans for). Along that nominal trajectory
:math:`x^\\circ_k`, :math:`u^\\circ_k` the cascade's own feedback is evaluated sample by sample
(its filters and integrators running), and the profile is the difference in the autopilot's
normalised command space,

.. math:: n^{ff}_k = W^{-1} M\\, u^\\circ_k - n^{fb}(x^\\circ_k, z_k),

so that cascade plus profile issues exactly the MPC's command while the vehicle follows the
nominal manoeuvre (the pre-shot lead and the post-shot counter-torque), and its feedback acts
only on what departs from it (a late trigger, a stronger round). Linear in the deviation, this
is the same as feeding the manoeuvre's attitude and rate forward as set-points; as a torque
offset it needs nothing of the autopilot but one addition after the rate controller, started
by the same event that fires the shot, where the firmware's saturation handling sees it as the
cascade does (``tests/design/test_cascade_ff_firmware.py`` checks both against the firmware
references sample by sample):

- **PX4**: to the torque and thrust set-points the rate controller publishes
  (``vehicle_torque_setpoint``, ``vehicle_thrust_setpoint``, in ``MulticopterRateControl::Run``
  after the yaw torque's low-pass) before the control allocator, whose status then stops the
  integrators;
- **ArduPilot**: to the rate PIDs' outputs before the mixer, the mixer inputs the SystemID
  mode excites (``AC_AttitudeControl::actuator_roll/pitch/yaw_sysid``, added in
  ``rate_controller_run`` and reset every loop; ``ArduCopter/mode_systemid.cpp``'s
  ``MIX_ROLL/PITCH/YAW`` axes), whose saturation flags then stop the integrators.

Neither firmware exposes that addition to parameters or to stock scripting (ArduPilot's Lua
bindings read offer no mixer input), so the profile is played by a custom build: a patch to
PX4's rate controller, an ArduPilot flight mode or ``AC_CustomControl`` backend, each playing
the exported ``.ff.h`` array from the trigger event.

Sample :math:`j` of a profile holds over :math:`[t_s + (j - \\ell)/f, t_s + (j - \\ell + 1)/f)`
for a trigger commanded at :math:`t_s` with :math:`\\ell` lead samples: moving the trigger
moves the profile with it, to the sample.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from recoilctl.design.autopilot.cascade import Cascade, FeedForward
from recoilctl.design.controller import Controller
from recoilctl.linearize.discretize import discretize
from recoilctl.linearize.linear_model import linearize
from recoilctl.ocp.plants.model import PlantModel
from recoilctl.design.mpc.preview import interval_disturbances
from recoilctl.ocp.recoil.pulse import Pulse
from recoilctl.ocp.plants.trim import OperatingPoint

POST_S = 0.6
"""How long after the trigger the profile lasts [s]: the manoeuvre's counter-torque and the
return to hover. What the MPC does after that is its slow horizontal-position recovery, a held
tilt (under 1 % of the profile's peak torque on the default study, decaying over seconds) that
the cascade, which holds attitude and height only, leaves out: the profile ends there."""


def nominal_manoeuvre(reference: Controller, model: PlantModel, op: OperatingPoint, *,
                      pulse: Pulse, recoil_input: np.ndarray, shot: float, samples: int,
                      jitter: float = 0.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``reference`` through one shot at ``shot`` [s] on the sampled linear model.

    Returns
    -------
    t, x, u : numpy.ndarray
        Sample times [s] (``samples``), states and commands at each.
    """
    dt = 1.0 / reference.rate_hz
    lin = linearize(model, op)
    disc = discretize(lin, dt)
    k0 = math.floor(shot / dt + 1e-9)
    first, w = interval_disturbances(lin.A, lin.E @ np.asarray(recoil_input, float), pulse,
                                     dt=dt, delay=max(0.0, shot - k0 * dt), jitter=jitter)
    kick = {k0 + first + i: row for i, row in enumerate(w)}
    x_trim, u_trim = np.asarray(op.x, float), np.asarray(op.u, float)
    x = x_trim.copy()
    z = reference.initial_internal()
    ts, xs, us = [], [], []
    for k in range(samples):
        t = k * dt
        u, z = reference.step(t, x, z)
        ts.append(t), xs.append(x.copy()), us.append(np.asarray(u, float))
        x = x_trim + disc.Ad @ (x - x_trim) + disc.Bd @ (u - u_trim) + kick.get(k, 0.0)
    return np.array(ts), np.array(xs), np.array(us)


def feedforward_profile(base: Cascade, reference: Controller, *, model: PlantModel,
                        op: OperatingPoint, pulse: Pulse, recoil_input: np.ndarray,
                        shot: float, lead: int, post_s: float = POST_S,
                        jitter: float = 0.0) -> FeedForward:
    """The profile of ``reference``'s manoeuvre for the cascade ``base`` (module docstring).

    Parameters
    ----------
    base : Cascade
        The cascade the profile is played on (without a profile).
    reference : Controller
        The preview MPC, built for one shot at ``shot`` at ``base``'s rate.
    shot : float
        Its commanded shot time [s], a whole number of samples after ``lead`` samples.
    lead : int
        Samples before the trigger the profile starts (the MPC's horizon covers them).
    post_s : float
        Profile length after the trigger [s].
    jitter : float
        Trigger jitter the MPC plans for [s].
    """
    rate = base.rate_hz
    k0 = int(round(shot * rate))
    post = int(math.ceil(post_s * rate))
    t, x, u = nominal_manoeuvre(reference, model, op, pulse=pulse, recoil_input=recoil_input,
                                shot=shot, samples=k0 + post, jitter=jitter)
    to_n = np.linalg.solve(base.wrench_matrix, base.frame.mixer)
    z = base.initial_internal()
    rows = []
    for tk, xk, uk in zip(t, x, u):
        n_fb, z = base.normalised(float(tk), xk, z)
        rows.append(to_n @ uk - n_fb)
    values = np.array(rows)[k0 - lead:]
    return FeedForward(rate_hz=rate, lead=lead, values=values)


def played(profile: FeedForward, shots: Sequence[float]) -> FeedForward:
    """``profile`` played at the commanded ``shots`` [s]."""
    return FeedForward(rate_hz=profile.rate_hz, lead=profile.lead, values=profile.values,
                       shots=tuple(float(s) for s in shots))


def in_autopilot_units(profile: FeedForward, base: Cascade, w_target: np.ndarray
                       ) -> np.ndarray:
    """``(n, 1 + n_axes)`` profile for another autopilot's normalisation ``w_target``, in its
    FRD axis signs (thrust positive up)."""
    values = np.linalg.solve(w_target, base.wrench_matrix @ profile.values.T).T
    return values * np.r_[1.0, np.asarray(base.frame.signs)]


def profile_csv(values: np.ndarray, *, rate_hz: float, lead: int, axes: Sequence[str],
                autopilot: str) -> str:
    """The profile as CSV: time after the trigger [s], then the normalised collective thrust
    and torque per axis of ``autopilot`` (FRD signs)."""
    lines = [f"# recoil feed-forward, {autopilot} normalised units, {rate_hz:g} Hz, sample j "
             f"holds from t_s + (j - {lead})/f; add to the torque/thrust set-points",
             ",".join(["t_s", "thrust"] + [f"torque_{a}" for a in axes])]
    for j, row in enumerate(values):
        t = (j - lead) / rate_hz
        lines.append(",".join([f"{t:.9g}"] + [f"{v:.9g}" for v in row]))
    return "\n".join(lines) + "\n"


def _c_float(value: float) -> str:
    """A C float literal (``250.0f``, ``4.46e-16f``)."""
    text = f"{value:.9g}"
    return (text if any(c in text for c in ".e") else text + ".0") + "f"


def profile_c_array(values: np.ndarray, *, rate_hz: float, lead: int, axes: Sequence[str],
                    autopilot: str, name: str) -> str:
    """The profile as a C header: ``<name>_ff[N][1 + n_axes]`` (float), its rate and lead."""
    ident = "".join(ch if ch.isalnum() else "_" for ch in name).strip("_") or "design"
    macro = ident.upper()
    cols = ", ".join(["thrust"] + [f"torque_{a}" for a in axes])
    body = ",\n".join("    {" + ", ".join(_c_float(v) for v in row) + "}" for row in values)
    return (f"/* Recoil feed-forward of {name}: {autopilot} normalised units (FRD), columns "
            f"{cols}. Sample j holds from the trigger + (j - {macro}_FF_LEAD) / "
            f"{macro}_FF_RATE_HZ s; add it to the rate controller's output. */\n"
            f"#ifndef {macro}_FF_H\n#define {macro}_FF_H\n\n"
            f"#define {macro}_FF_RATE_HZ {_c_float(rate_hz)}\n#define {macro}_FF_LEAD {lead}\n"
            f"#define {macro}_FF_SAMPLES {len(values)}\n"
            f"#define {macro}_FF_COLUMNS {values.shape[1]}\n\n"
            f"static const float {ident}_ff[{macro}_FF_SAMPLES][{macro}_FF_COLUMNS] = {{\n"
            f"{body}\n}};\n\n#endif\n")
