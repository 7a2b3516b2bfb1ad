"""The two problems of the MPC benchmark: the default study's planar plant and the quad3d.

Both have first-order motor lag and are sampled at :data:`RATE_HZ`: ``planar3dof-lag`` (the
default study's plant and launcher: 8 states, 2 inputs, horizon 60) and ``quad3d-lag`` (the
default quad3d with the same pistol: 16 states, 4 inputs, horizon 40). The MPC on both is
the aim-hold tuning (:meth:`Problem.weights`): its pre-spin saturates a rotor through the
shot, so every benchmark times the constrained step, the hard case.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from recoilctl.study.build import build_plant
from recoilctl.design.mpc.mpc_design import MPCWeights, mpc_weights
from recoilctl.ocp.plants import quad3d
from recoilctl.ocp.plants.model import PlantModel
from recoilctl.ocp.recoil.mount import recoil_input
from recoilctl.ocp.recoil.pulse import Pulse
from recoilctl.ocp.plants.trim import OperatingPoint, operating_point
from recoilctl.study import load_study
from recoilctl.validate.scenario import Scenario

RATE_HZ = 200.0
"""Sample rate of both problems [Hz] (5 ms)."""
HORIZON = {"planar3dof-lag": 60, "quad3d-lag": 40}
"""Horizon [samples] of the full run."""
QUICK_HORIZON = {"planar3dof-lag": 20, "quad3d-lag": 12}
"""Horizon [samples] of the quick run (a smoke test of the machinery, not a benchmark)."""


@dataclass(frozen=True)
class Problem:
    """One benchmark problem: plant, trim, launcher, horizon and rate.

    Parameters
    ----------
    name : str
        ``planar3dof-lag`` or ``quad3d-lag``.
    model : PlantModel
        The nonlinear plant.
    op : OperatingPoint
        Its trim.
    pulse : Pulse
        The recoil pulse of the shot.
    recoil_input : numpy.ndarray
        Disturbance per newton of recoil :math:`b`
        (:func:`recoilctl.ocp.recoil.mount.recoil_input`).
    horizon : int
        MPC horizon [samples].
    rate_hz : float
        Sample rate [Hz].
    launcher_direction : (float, float, float), optional
        Body unit vector the barrel points along (three-axis plants).
    """

    name: str
    model: PlantModel
    op: OperatingPoint
    pulse: Pulse
    recoil_input: np.ndarray
    horizon: int
    rate_hz: float
    launcher_direction: tuple[float, float, float] | None = None

    def weights(self, hold: str = "aim") -> MPCWeights:
        """The MPC cost the benchmarks use: the aim-hold tuning (module docstring) unless
        ``hold="station"``, the default design's."""
        return mpc_weights(self.model, hold)

    def shot_scenario(self, steps: int) -> Scenario:
        """A closed loop of ``steps`` samples from trim with one shot at its middle sample."""
        dt = 1.0 / self.rate_hz
        return Scenario(t_end=steps * dt, output_dt=min(dt, 0.001), x0=self.op.x,
                        pulse=self.pulse, recoil_input=self.recoil_input,
                        shots=(round((steps // 2) * dt, 12),))


def problems(*, quick: bool = False) -> list[Problem]:
    """The two problems (module docstring); ``quick`` shortens the horizons."""
    study = load_study()
    pulse = study.launcher.pulse
    horizons = QUICK_HORIZON if quick else HORIZON
    planar = build_plant(study)
    quad = quad3d.build()
    return [Problem("planar3dof-lag", planar, operating_point(planar), pulse,
                    recoil_input(planar, offset=study.launcher.offset),
                    horizons["planar3dof-lag"], RATE_HZ),
            Problem("quad3d-lag", quad, operating_point(quad), pulse, recoil_input(quad),
                    horizons["quad3d-lag"], RATE_HZ,
                    launcher_direction=tuple(quad.params.launcher_direction))]
