"""Simulation results: time, named states, controls, disturbances and shot events."""

from __future__ import annotations

import csv
import io
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from recoilctl.ocp.plants.signals import Signal, index_of
from recoilctl.validate.scenario import ShotEvent


@dataclass(frozen=True)
class Trajectory:
    """A sampled closed-loop response.

    Parameters
    ----------
    t : numpy.ndarray
        Output times [s], shape ``(N,)``.
    x : numpy.ndarray
        True plant states, shape ``(N, nx)``.
    u : numpy.ndarray
        Commands applied (after actuator limits) at each output time, ``(N, nu)``.
    d : numpy.ndarray
        Recoil disturbance inputs at each output time, ``(N, nd)``.
    states, controls, disturbances : tuple of Signal
        Names and units of the columns.
    shots : tuple of ShotEvent
        Every shot, with its actual pulse start.
    saturated : numpy.ndarray
        Whether any command was clipped by the actuator limits, per output time, ``(N,)``.
    attitude_states : tuple of str
        The attitude states the controller aims (``theta``, or ``phi, theta, psi``).
    attitude_command : numpy.ndarray
        The attitude the controller asked of its inner loop, held over each sample,
        ``(N, len(attitude_states))`` [rad].
    info : dict
        Plant, controller kind and rate, solver statistics.
    aim_states : tuple of str
        The plant's states that point the barrel (:attr:`PlantModel.aim
        <recoilctl.ocp.plants.model.PlantModel.aim>`); empty: the same as ``attitude_states``.
    """

    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    d: np.ndarray
    states: tuple[Signal, ...]
    controls: tuple[Signal, ...]
    disturbances: tuple[Signal, ...]
    shots: tuple[ShotEvent, ...]
    saturated: np.ndarray
    attitude_states: tuple[str, ...] = ()
    attitude_command: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    info: dict[str, Any] = field(default_factory=dict)
    aim_states: tuple[str, ...] = ()

    @property
    def pointing_states(self) -> tuple[str, ...]:
        """The states the aim and exit metrics judge: ``aim_states``, else
        ``attitude_states``."""
        return self.aim_states or self.attitude_states

    def state(self, name: str) -> np.ndarray:
        """Time series of the state called ``name``."""
        return self.x[:, index_of(self.states, name)]

    def control(self, name: str) -> np.ndarray:
        """Time series of the command called ``name``."""
        return self.u[:, index_of(self.controls, name)]

    def columns(self) -> dict[str, np.ndarray]:
        """Every series by column name, time first (``t`` [s])."""
        cols = {"t": self.t}
        for group, data in ((self.states, self.x), (self.controls, self.u),
                            (self.disturbances, self.d)):
            for i, sig in enumerate(group):
                cols[sig.name] = data[:, i]
        return cols

    def to_csv(self) -> str:
        """CSV text: a header of ``name [unit]`` and one row per output time."""
        units = {"t": "s"} | {s.name: s.unit for s in self.states + self.controls
                              + self.disturbances}
        cols = self.columns()
        buf = io.StringIO()
        writer = csv.writer(buf, lineterminator="\n")
        writer.writerow([f"{k} [{units[k]}]" for k in cols])
        writer.writerows(zip(*(np.char.mod("%.10g", v) for v in cols.values())))
        return buf.getvalue()

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready data: ``t``, ``states``, ``controls``, ``disturbances``, ``shots``."""
        def named(group: tuple[Signal, ...], data: np.ndarray) -> dict[str, list[float]]:
            return {s.name: data[:, i].tolist() for i, s in enumerate(group)}

        return {"t": self.t.tolist(), "states": named(self.states, self.x),
                "controls": named(self.controls, self.u),
                "disturbances": named(self.disturbances, self.d),
                "shots": [{"index": s.index, "commanded": s.commanded, "fired": s.fired,
                           "duration": s.duration, "impulse": s.impulse} for s in self.shots],
                "units": {s.name: s.unit for s in self.states + self.controls
                          + self.disturbances},
                "info": self.info}
