"""A closed-form design's samples between pulses, rolled out in compiled chunks: the batch
simulator's fast path (:mod:`recoilctl.validate.batch`).

Between pulses every sample of a closed-form design is the same function of the state: the
sample of :class:`recoilctl.validate.sampling.Sampler` (the reading with its noise, the
attitude estimator's :func:`~recoilctl.validate.sensing.corrected`, the design's sample
:meth:`~recoilctl.design.controller.Controller.sampled`, the clip to the actuators,
:func:`~recoilctl.validate.sampling.clip`) and the plain RK4 substeps. :func:`rollout`
strings :data:`CHUNK` of them together (``casadi.Function.mapaccum``) for every world at
once, so that one call of compiled C advances :data:`CHUNK` samples where the per-sample
loop makes two compiled calls and a dozen numpy operations a sample (about 30 us a sample for
one world).

The arithmetic is the per-sample loop's, operation for operation, so a world's trajectory is
the same to the last bit whichever way its samples are stepped: with the chunks, without
them, or in a batch whose other worlds' pulses cut the chunks elsewhere. The fast path reads
the state at the sample itself, so it serves worlds without a sensor delay.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from recoilctl.ocp.plants.model import PlantModel
from recoilctl.validate.compiled_plant import CompiledFunction
from recoilctl.validate.sampling import clip
from recoilctl.validate.sensing import corrected

CHUNK = 64
"""Samples per call of the compiled rollout."""


def _sample(model: PlantModel, law: ca.Function, free: ca.Function, angles: list[int],
            quiet: ca.DM) -> ca.Function:
    """One sample of one world, ``(x, z, estimate, previous, t, p, b, gain, noise, delta) ->
    (x_next, z_next, estimate, reading, substeps, applied, attitude, clipped)``."""
    nx, na = model.nx, len(angles)
    x, z = ca.SX.sym("x", nx), ca.SX.sym("z", law.size1_in(1))
    est, prev = ca.SX.sym("estimate", na), ca.SX.sym("previous", nx)
    t, p, b = ca.SX.sym("t"), ca.SX.sym("p", len(model.p)), ca.SX.sym("b", model.nd)
    gain, noise, delta = ca.SX.sym("gain", na), ca.SX.sym("noise", nx), ca.SX.sym("delta", nx)
    measured = x + noise
    estimate = est
    if na:
        # sensing.measure: the correction, and the reading where K = 1.
        update = corrected(est, x[angles] - prev[angles], delta[angles], measured[angles], gain)
        estimate = ca.if_else(gain == 1.0, measured[angles], update)
        measured = ca.vertcat(*[estimate[angles.index(i)] if i in angles else measured[i]
                                for i in range(nx)])
    cmd, z_next, attitude = law(measured, z)
    applied, clipped = clip(cmd, model.u_min, model.u_max)
    substeps = free(x, applied, t, p, b, quiet)
    return ca.Function("rc_rollout_sample", [x, z, est, prev, t, p, b, gain, noise, delta],
                       [substeps[:, -1], z_next, estimate, x, substeps, applied, attitude,
                        clipped])


def rollout(model: PlantModel, law: ca.Function, free: ca.Function, *, angles: list[int],
            quiet: ca.DM, worlds: int) -> CompiledFunction:
    """:data:`CHUNK` samples of ``worlds`` worlds, compiled (module docstring).

    Parameters
    ----------
    model : PlantModel
        The plant's structure.
    law : casadi.Function
        The design's sample ``(x, z) -> (u, z_next, attitude)``.
    free : casadi.Function
        The plain sample's substeps ``(x, u, t, p, b, shot) -> (nx, m)``.
    angles : list of int
        The estimated angle states.
    quiet : casadi.DM
        The shot argument of a sample without a pulse.
    worlds : int
        Worlds stepped together.

    Returns
    -------
    CompiledFunction
        ``(x, z, estimate, previous, t, p, b, gain, noise, delta)``, world-major, ``t`` and
        the noises per sample, to ``(x, z, estimate, previous)`` at the chunk's end and per
        sample its substeps, applied command, attitude command and whether it was clipped.
    """
    one = _sample(model, law, free, angles, quiet).mapaccum("rc_rollout_chain", CHUNK, 4)
    x, z = ca.MX.sym("x", model.nx), ca.MX.sym("z", law.size1_in(1))
    est, prev = ca.MX.sym("estimate", len(angles)), ca.MX.sym("previous", model.nx)
    t = ca.MX.sym("t", 1, CHUNK)
    p, b, gain = ca.MX.sym("p", len(model.p)), ca.MX.sym("b", model.nd), ca.MX.sym(
        "gain", len(angles))
    noise, delta = ca.MX.sym("noise", model.nx, CHUNK), ca.MX.sym("delta", model.nx, CHUNK)
    out = one(x, z, est, prev, t, ca.repmat(p, 1, CHUNK), ca.repmat(b, 1, CHUNK),
              ca.repmat(gain, 1, CHUNK), noise, delta)
    last = [o[:, -1] for o in out[:4]]
    chunk = ca.Function("rc_rollout", [x, z, est, prev, t, p, b, gain, noise, delta],
                        last + list(out[4:]))
    return CompiledFunction(chunk.map(worlds))


def chunk_of(noise: np.ndarray, k: int) -> np.ndarray:
    """A chunk's noise from sample ``k``: ``(worlds, CHUNK, nx)`` of per-world ``(samples,
    nx)`` draws stacked ``(samples, worlds, nx)``."""
    return np.ascontiguousarray(noise[k:k + CHUNK].transpose(1, 0, 2))
