"""The condensed phase QPs the preview MPC's builds share.

The firing-rate search builds a preview MPC again for every interval it tries, and the
validation for every scenario. Most of a build's phases recur from the last build: a shot in
view at the same sample and delay gives the same phase QP whatever the interval, and its
condensation (:func:`recoilctl.design.mpc.qp.condense`, about 3 ms a phase) is the larger part of a
build. :func:`condensed` keeps the last :data:`KEPT` condensed forms, by the content of the
phase QP, read-only so that no controller can change another's.
"""

from __future__ import annotations

import dataclasses
import hashlib
from collections import OrderedDict

import numpy as np

from recoilctl.design.mpc.qp import PreviewQP, QPForm, condense

KEPT = 160
"""Condensed forms kept (about 0.5 MB each for the planar MPC's 60-sample horizon): two
builds' phases."""

_FORMS: OrderedDict[bytes, QPForm] = OrderedDict()


def digest(qp: PreviewQP) -> bytes:
    """A digest of every array of ``qp``, with its shape and type."""
    h = hashlib.blake2b(digest_size=20)
    for f in dataclasses.fields(qp):
        a = np.ascontiguousarray(getattr(qp, f.name))
        h.update(f"{f.name}{a.shape}{a.dtype.str}".encode())
        h.update(a.tobytes())
    return h.digest()


def _read_only(form: QPForm) -> QPForm:
    for f in dataclasses.fields(form):
        value = getattr(form, f.name)
        for a in ([value.data, value.indices, value.indptr] if hasattr(value, "indptr")
                  else [value] if isinstance(value, np.ndarray) else []):
            a.setflags(write=False)
    return form


def condensed(qp: PreviewQP, maps: tuple[np.ndarray, np.ndarray, np.ndarray]) -> QPForm:
    """``condense(qp, maps)``, from the last :data:`KEPT` when ``qp`` is among them.

    ``maps`` must be :func:`~recoilctl.design.mpc.qp.prediction` of ``qp``'s own dynamics and
    horizon, which the digest of ``qp`` covers.
    """
    key = digest(qp)
    form = _FORMS.get(key)
    if form is None:
        form = _FORMS[key] = _read_only(condense(qp, maps))
        while len(_FORMS) > KEPT:
            _FORMS.popitem(last=False)
    else:
        _FORMS.move_to_end(key)
    return form
