"""What a design kind declares: its name, its settings, how it is built and rebuilt.

A kind (``pid``, ``lqr``, ``mpc``, ...) is one :class:`DesignKind` value in its own module
(``*_kind.py`` in its family's folder: ``laws/``, ``mpc/``, ``autopilot/``), listed once in
:mod:`recoilctl.design.registry`. Everything that needs to know the kinds -- study validation,
``recoilctl design --method``, the main job's candidate designs, gain-table export and rebuild --
reads them from the registry, so adding a kind touches its own module and one registry line.

A design is built from a :class:`DesignSpec`: the plant, its trim and the design's settings as
plain validated values. No kind reads a study file; the study loader turns its
``[controller]`` table into a spec.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any, Callable, Mapping

import numpy as np

from recoilctl.design.controller import Controller
from recoilctl.design.gains import GainTable
from recoilctl.ocp.plants.model import PlantModel
from recoilctl.ocp.recoil.pulse import Pulse
from recoilctl.ocp.plants.trim import OperatingPoint

DesignFactory = Callable[[tuple[float, ...], float], Controller]
"""Builds a design for the times a scenario's shots are due [s] (commanded plus the trigger's
known latency) and the trigger jitter planned for [s]: designs that anticipate the shot (a
preview MPC) are told what a flight controller would know."""


class OptionError(ValueError):
    """A design setting is malformed.

    Parameters
    ----------
    message : str
        The reason.
    where : str
        Where inside the option the fault is (``".Q.theta"``, ``"[2][0]"``; ``""`` for the
        option itself), appended to the option's key path in the message the user sees.
    """

    def __init__(self, message: str, where: str = ""):
        super().__init__(message)
        self.where = where


@dataclass(frozen=True)
class Option:
    """One setting a kind takes in ``[controller]`` besides kind, rate, gains and limiting.

    Parameters
    ----------
    name : str
        Key in ``[controller]``.
    unit : str
        Unit of the value (``"1"`` for flags and counts).
    doc : str
        What the setting does, and its default.
    parse : callable
        ``parse(value) -> value``: checks a value as read from TOML and returns it in the form
        the builder takes; raises :class:`OptionError`.
    required : bool
        Whether the kind cannot be built without it.
    """

    name: str
    unit: str
    doc: str
    parse: Callable[[Any], Any]
    required: bool = False


@dataclass(frozen=True)
class DesignSpec:
    """Everything a design is built from, as validated values.

    Parameters
    ----------
    model : PlantModel
        The plant.
    op : OperatingPoint
        Its trim.
    rate_hz : float
        Controller sample rate [Hz].
    gains : Mapping[str, float]
        Gains by the kind's gain names [the kind's gain units].
    options : Mapping[str, Any]
        The kind's :class:`Option` values that were given, parsed.
    saturate, anti_windup : bool
        Clip commands to the actuator bounds; hold integrators while clipped.
    preset : str or None
        A named gain configuration of the kind (the thesis's Fig. 5.6 rows for ``pid``).
    setpoint : Mapping[str, float]
        References by state name (the trim when empty) [state units].
    shots : tuple of float
        When the shots are due to fire [s]: the commanded times plus the trigger's known
        latency (what a feed-forward design plans with).
    jitter : float
        Upper bound of the trigger delay [s].
    pulse : Pulse or None
        The launcher's recoil pulse; None when the study has no launcher.
    recoil_input : numpy.ndarray or None
        Disturbance per newton of recoil (:func:`recoilctl.ocp.recoil.mount.recoil_input`).
    """

    model: PlantModel
    op: OperatingPoint
    rate_hz: float
    gains: Mapping[str, float] = field(default_factory=lambda: MappingProxyType({}))
    options: Mapping[str, Any] = field(default_factory=lambda: MappingProxyType({}))
    saturate: bool = False
    anti_windup: bool = False
    preset: str | None = None
    setpoint: Mapping[str, float] = field(default_factory=lambda: MappingProxyType({}))
    shots: tuple[float, ...] = ()
    jitter: float = 0.0
    pulse: Pulse | None = None
    recoil_input: np.ndarray | None = None


@dataclass(frozen=True)
class CandidateBase:
    """What the main job hands every kind to propose its candidate designs.

    Parameters
    ----------
    model, op : PlantModel, OperatingPoint
        Plant and trim.
    rate_hz : float
        Sample rate of every candidate [Hz].
    pulse : Pulse or None
        The launcher's recoil pulse.
    recoil_input : numpy.ndarray or None
        Disturbance per newton of recoil.
    tuned : Mapping[str, float] or None
        The analogy-tuned planar PID gains (thesis §3.2), when the tuning ran.
    """

    model: PlantModel
    op: OperatingPoint
    rate_hz: float
    pulse: Pulse | None
    recoil_input: np.ndarray | None
    tuned: Mapping[str, float] | None = None

    def spec(self, shots: tuple[float, ...], jitter: float, **settings: Any) -> DesignSpec:
        """A :class:`DesignSpec` of this base for a scenario's shots [s] and jitter [s]."""
        return DesignSpec(model=self.model, op=self.op, rate_hz=self.rate_hz, shots=shots,
                          jitter=jitter, pulse=self.pulse, recoil_input=self.recoil_input,
                          **settings)


Rebuilder = Callable[[GainTable, PlantModel, OperatingPoint, Mapping[str, Any] | None],
                     Controller]


@dataclass(frozen=True)
class DesignKind:
    """One design kind.

    Parameters
    ----------
    name : str
        The kind's name in studies, gain tables and ``--method``.
    summary : str
        One line: what the design is.
    build : callable
        ``build(spec: DesignSpec) -> Controller``; raises
        :class:`~recoilctl.design.controller.ControllerError` with the design's reason.
    rebuild : callable or None
        ``rebuild(table, model, op, study_params) -> Controller``: the controller an exported
        gain table describes, without redesigning (``study_params`` is what the table
        recorded of its study); None when the table does not determine the controller.
    gains : tuple of str
        Gain names the kind takes in ``[controller.gains]`` (none for designs whose gains
        follow from weights or poles).
    options : tuple of Option
        Its further ``[controller]`` settings.
    presets : tuple of str
        Names of the kind's gain configurations a study may pick with ``preset``.
    plants : tuple of str or None
        Plant models it applies to (None: every plant).
    candidates : callable or None
        ``candidates(base: CandidateBase) -> {name: DesignFactory}``: the designs of this
        kind that the main job compares (none when None).
    codegen : callable or None
        ``codegen(controller, model, *, name, prefix, precision, study_params) ->
        GeneratedCode``: the design as a C99 module (:mod:`recoilctl.design.codegen`); None
        when the kind has no code generator.
    """

    name: str
    summary: str
    build: Callable[[DesignSpec], Controller]
    rebuild: Rebuilder | None = None
    gains: tuple[str, ...] = ()
    options: tuple[Option, ...] = ()
    presets: tuple[str, ...] = ()
    plants: tuple[str, ...] | None = None
    candidates: Callable[[CandidateBase], Mapping[str, DesignFactory]] | None = None
    codegen: Callable[..., Any] | None = None

    def option(self, name: str) -> Option:
        """The option called ``name``."""
        for opt in self.options:
            if opt.name == name:
                return opt
        raise KeyError(name)

    def applies_to(self, model_name: str) -> bool:
        """Whether the kind can be designed for the plant model ``model_name``."""
        return self.plants is None or model_name in self.plants


def parse_flag(value: Any) -> bool:
    """A TOML boolean."""
    if not isinstance(value, bool):
        raise OptionError(f"must be true or false (got {value!r})")
    return value


def parse_count(value: Any) -> int:
    """A positive integer (a number of samples)."""
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise OptionError(f"must be a positive integer of samples (got {value!r})")
    return value


def number(value: Any, where: str = "", *, minimum: float | None = None) -> float:
    """A finite number, at least ``minimum`` when given."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise OptionError(f"must be a number (got {value!r})", where)
    if not math.isfinite(value):
        raise OptionError(f"must be finite (got {value!r})", where)
    if minimum is not None and value < minimum:
        raise OptionError(f"must be >= {minimum:g} (got {value!r})", where)
    return float(value)


def parse_names(value: Any) -> tuple[str, ...]:
    """A list of signal names."""
    if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
        raise OptionError(f"must be a list of output names (got {value!r})")
    return tuple(value)
