"""The design kinds, each listed once: the one place that knows which kinds there are.

Study validation, ``recoilctl design --method``, the main job's candidate designs and the
rebuild of exported gain tables all look kinds up here. A kind is declared in its own module
(``*_kind.py`` in its family's folder); :func:`register` adds one from outside the package.
"""

from __future__ import annotations

from recoilctl.design.kind import DesignKind
from recoilctl.design.laws import lqr_kind as lqr
from recoilctl.design.laws import pd_kind as pd
from recoilctl.design.laws import pid_kind as pid
from recoilctl.design.laws import place_kind as place
from recoilctl.design.mpc import mpc_kind as mpc
from recoilctl.design.autopilot import cascade_ff_kind as cascade_ff
from recoilctl.design.autopilot import cascade_kind as cascade

_KINDS: dict[str, DesignKind] = {k.name: k for k in (
    pid.KIND,
    pd.KIND,
    lqr.KIND,
    place.KIND,
    mpc.KIND,
    cascade.KIND,
    cascade_ff.KIND,
)}


class UnknownKindError(KeyError):
    """No design kind has that name."""

    def __str__(self) -> str:
        return str(self.args[0])


def kinds() -> tuple[DesignKind, ...]:
    """Every registered kind, in registration order."""
    return tuple(_KINDS.values())


def names() -> tuple[str, ...]:
    """The registered kinds' names, in registration order."""
    return tuple(_KINDS)


def kind(name: str) -> DesignKind:
    """The kind called ``name``.

    Raises
    ------
    UnknownKindError
        Naming the registered kinds.
    """
    try:
        return _KINDS[name]
    except (KeyError, TypeError):
        raise UnknownKindError(f"unknown kind {name!r} (expected one of "
                               f"{', '.join(_KINDS)})") from None


def register(new: DesignKind) -> DesignKind:
    """Add a kind (an extension's, or a test's); its name must be new."""
    if new.name in _KINDS:
        raise ValueError(f"a design kind named {new.name!r} is already registered")
    _KINDS[new.name] = new
    return new


def unregister(name: str) -> None:
    """Remove the kind called ``name`` (added by :func:`register`)."""
    kind(name)
    del _KINDS[name]
