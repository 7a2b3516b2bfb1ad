"""The physical limit's firing interval: the shortest interval any controller could sustain
under the same requirements (:mod:`recoilctl.ocp.limit.station_burst` per interval, the bisection of
:mod:`recoilctl.validate.firing`).

An interval is feasible when IPOPT converges on the station-keeping burst and its optimal
station excursion is within ``station_m``; the exit, tilt and settling requirements are the
problem's constraints, so a converged optimum meets them (the check reports the optimum's
own figures).
"""

from __future__ import annotations

import numpy as np

from recoilctl.ocp.plants.model import PlantModel
from recoilctl.ocp.recoil.pulse import Pulse
from recoilctl.ocp.limit.station_burst import BURST_SETTINGS, station_burst
from recoilctl.ocp.limit.transcription import TranscriptionSettings
from recoilctl.ocp.plants.trim import OperatingPoint
from recoilctl.validate.firing import FiringInterval, FiringSearch, firing_interval
from recoilctl.validate.requirements import BurstCheck, Requirements, judged

OCP_SETTLE_S = 0.5
"""Horizon after the last shot of the OCP's burst [s]."""


def limit_firing_interval(model: PlantModel, op: OperatingPoint, *, pulse: Pulse,
                          recoil_input: np.ndarray, first_shot: float, rate_hz: float,
                          requirements: Requirements, search: FiringSearch,
                          tol_rate_deg_s: float = 5.0, output_dt: float = 1e-3,
                          settings: TranscriptionSettings = BURST_SETTINGS
                          ) -> FiringInterval:
    """Bisect the station-keeping burst OCP for its shortest feasible interval.

    Parameters
    ----------
    model, op : PlantModel, OperatingPoint
        Planar plant and trim.
    pulse, recoil_input
        Recoil pulse and its disturbance direction.
    first_shot : float
        Time of the first shot [s] (on the sample grid).
    rate_hz : float
        Controller sample rate [Hz].
    requirements : Requirements
        The bounds (station, exit, tilt, settling).
    search : FiringSearch
        Shots per burst, range and resolution.
    tol_rate_deg_s : float
        Rate bound of the settled aim [deg/s].
    output_dt : float
        Node spacing of the OCP [s].
    settings : TranscriptionSettings
        Discretisation and solver options (default
        :data:`~recoilctl.ocp.limit.station_burst.BURST_SETTINGS`).
    """
    r = requirements

    def fly(interval: float) -> BurstCheck:
        shots = tuple(round(first_shot + k * interval, 9) for k in range(search.shots))
        sol = station_burst(model, op, pulse=pulse, recoil_input=recoil_input, shots=shots,
                            settle=OCP_SETTLE_S, rate_hz=rate_hz, exit_tol_deg=r.exit_tol_deg,
                            max_tilt_deg=r.max_tilt_deg, recovery_tol_deg=r.recovery_tol_deg,
                            recovery_tol_rate_deg_s=tol_rate_deg_s, output_dt=output_dt,
                            settings=settings)
        if not sol.success:
            return BurstCheck(exit_error_deg=sol.exit_error_deg,
                              station_excursion_m=sol.station_excursion_m,
                              max_tilt_deg=sol.max_tilt_deg, recovered=False,
                              misses=(f"IPOPT: {sol.status}",))
        return judged(r, exit_error_deg=sol.exit_error_deg,
                      station_excursion_m=sol.station_excursion_m,
                      max_tilt_deg=sol.max_tilt_deg, recovered=True)

    return firing_interval(fly, rate_hz=rate_hz, search=search)
