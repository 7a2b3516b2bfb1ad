"""Study files: one TOML file describing plant, launcher, controller and scenario.

``load_study(path, overrides)`` reads and validates a study and returns an immutable
:class:`Study`; without a path it returns the built-in default study :data:`DEFAULT_STUDY`.
Every rejection is a :class:`StudyError` whose message starts with the dotted key path.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType
from typing import Any, Callable, Mapping

import numpy as np

from recoilctl.design.controller import Controller, ControllerError
from recoilctl.design.pd import GAIN_NAMES as PD_GAIN_NAMES
from recoilctl.design.lqr import default_weights, lqr
from recoilctl.design.pd import quad_pd
from recoilctl.design.mpc import mpc
from recoilctl.design.place import place
from recoilctl.design.pid import GAIN_NAMES, PIDSettings, planar_pid
from recoilctl.design.presets import PRESETS as THESIS_PRESETS
from recoilctl.design.presets import preset_gains, reference_gains
from recoilctl.ocp.launcher import preset as launcher_preset
from recoilctl.ocp.model import PlantModel
from recoilctl.ocp.mount import recoil_input
from recoilctl.ocp.params import ParameterError, validate
from recoilctl.ocp.plants import PLANTS
from recoilctl.ocp.recoil import Pulse, RecoilError, pulse, pulse_from_table
from recoilctl.ocp.trim import OperatingPoint
from recoilctl.validate.evaluate import Judging
from recoilctl.validate.scenario import Scenario

DEFAULT_STUDY = """\
# Built-in default study: an iris-class quadcopter carrying the thesis's .32 pistol 5 cm below
# its centre of mass, in the pitch plane, with first-order motor lag.
[plant]
model = "planar3dof"

[plant.params]
m = 2.18          # kg: PX4 SITL iris airframe 1.5 kg + 0.68 kg pistol (thesis Fig. 2.7)
I = 0.0331        # kg m^2: iris Iyy 0.029125 + pistol 0.05 m below the combined COM,
                  # airframe COM shift 0.0227 m, pistol's own 0.68*0.163^2/12
L1 = 0.13         # m: iris rotor x-offset (rear pair)
L2 = 0.13         # m: iris rotor x-offset (front pair)
g = 9.81          # m/s^2: thesis value
tau_motor = 0.02  # s: between the iris motor time constants 12.5 ms (up) and 25 ms (down)
f_max = 14.14     # N: two iris rotors, 2 x 5.84e-6 N/(rad/s)^2 x (1100 rad/s)^2

[launcher]
preset = "thesis-32acp"  # ~1.3 N s over the thesis's 0.593 ms barrel time
offset = 0.05            # m: barrel axis below the centre of mass (the thesis's Q)

[controller]
kind = "pid"
rate_hz = 250.0
# PD on theta (inner loop ~8 rad/s), PD on x (~1.5 rad/s) and on y (~3 rad/s), all zeta ~0.8
[controller.gains]
kp_theta = 2.1
kd_theta = 0.42
kp_x = 0.48
kd_x = 0.51
kp_y = 19.6
kd_y = 10.5

[scenario]
t_end = 3.0
output_dt = 0.001
shots = [0.5]
"""

CONTROLLER_KINDS = {"pid": GAIN_NAMES, "pd": PD_GAIN_NAMES, "lqr": (), "place": (),
                    "mpc": ()}
DESIGN_OPTIONS = {"pid": (), "pd": (), "lqr": ("weights", "integral", "discrete"),
                  "place": ("poles", "discrete"), "mpc": ("horizon", "preview")}
"""Design-specific ``[controller]`` keys beyond kind, rate_hz, gains and command limiting."""
PULSE_SHAPES = ("parabola", "rectangle", "half-sine", "table")


class StudyError(ValueError):
    """A study file is malformed; the message names the key path and the reason."""


@dataclass(frozen=True)
class PlantSpec:
    """``[plant]``: model name and its validated parameter dataclass."""

    model: str
    params: Any


@dataclass(frozen=True)
class LauncherSpec:
    """``[launcher]``: the recoil pulse and the mount geometry.

    Parameters
    ----------
    preset : str or None
        Launcher preset name, when one was used.
    pulse : Pulse
        Recoil force–time pulse [N over s].
    offset : float
        Planar models: perpendicular barrel offset below the centre of mass [m] (thesis Q).
    position, direction : tuple of float or None
        ``quad3d``: barrel position [m] and projectile direction (unit), body frame.
    dispersion_deg : float
        The launcher's own angular precision [deg] (preset value, else the thesis's 1.5 deg).
    """

    preset: str | None
    pulse: Pulse
    offset: float = 0.0
    dispersion_deg: float = 1.5
    position: tuple[float, float, float] | None = None
    direction: tuple[float, float, float] | None = None


@dataclass(frozen=True)
class ControllerSpec:
    """``[controller]``: design kind, sample rate [Hz], gains by name, command limiting.

    With ``preset`` (one of the thesis's Fig. 5.6 configurations) the gains are the SI
    reference for configuration 6, scaled by :func:`recoilctl.design.presets.preset_gains`;
    reference terms not given follow :func:`~recoilctl.design.presets.reference_gains`.
    """

    kind: str
    rate_hz: float
    gains: Mapping[str, float]
    saturate: bool = False
    anti_windup: bool = False
    preset: str | None = None
    options: Mapping[str, Any] = dataclasses.field(default_factory=dict)


@dataclass(frozen=True)
class ScenarioSpec:
    """``[scenario]``: what to simulate and how to judge it.

    Parameters
    ----------
    t_end, output_dt : float
        Simulated span and output spacing [s].
    initial : Mapping[str, float]
        Initial state values by name (others from trim) [state units].
    shots : tuple of float
        Commanded shot times [s]; a ``burst = {start, count, interval}`` expands into these.
    burst : Mapping[str, float] or None
        The burst as given, when one was.
    trigger_jitter : float
        Upper bound of the seeded uniform trigger delay [s].
    reference : Mapping[str, float]
        Setpoints by state name (hover at the origin when empty) [state units].
    sensor_noise : Mapping[str, float]
        Measurement noise standard deviation by state name [state units].
    sensor_delay : float
        Measurement age [s].
    seed : int
        Seed of every random draw.
    recovery_tol_deg, recovery_tol_rate_deg_s : float
        Recovery-time tolerances on attitude [deg] and attitude rate [deg/s].
    target_distance : float
        Distance to the target for shot patterns [m] (thesis §5.1: 1.76 m).
    """

    t_end: float = 3.0
    output_dt: float = 0.001
    initial: Mapping[str, float] = dataclasses.field(default_factory=dict)
    shots: tuple[float, ...] = (0.5,)
    burst: Mapping[str, float] | None = None
    trigger_jitter: float = 0.0
    reference: Mapping[str, float] = dataclasses.field(default_factory=dict)
    sensor_noise: Mapping[str, float] = dataclasses.field(default_factory=dict)
    sensor_delay: float = 0.0
    seed: int = 0
    recovery_tol_deg: float = 0.5
    recovery_tol_rate_deg_s: float = 5.0
    target_distance: float = 1.76


@dataclass(frozen=True)
class TuningSpec:
    """``[tuning]``: the spring–mass–damper analogy (thesis §3.2) settings.

    Parameters
    ----------
    zeta : float
        Target damping ratio of the equivalent system (1 = critically damped).
    wn : float or None
        Target natural frequency [rad/s]; default a quarter of the motor-lag corner.
    kp_theta, kd_theta : tuple of float
        Swept ranges [N m/rad], [N m s/rad]; default 1/4 to 4 times the study's gains.
    grid : int
        Points per axis.
    open_loops : tuple of str
        Loops opened for the sweep (default ``("x",)``: the thesis tuned the attitude loop).
    method : str
        ``"exact"`` (dominant poles) or ``"thesis"`` (logarithmic decrement) relationship.
    """

    zeta: float = 1.0
    wn: float | None = None
    kp_theta: tuple[float, float] | None = None
    kd_theta: tuple[float, float] | None = None
    grid: int = 40
    open_loops: tuple[str, ...] = ("x",)
    method: str = "exact"


@dataclass(frozen=True)
class Study:
    """A validated study: what to model, what kicks it, how it is controlled, what to run."""

    plant: PlantSpec
    launcher: LauncherSpec
    controller: ControllerSpec | None
    scenario: ScenarioSpec
    source: str
    tuning: TuningSpec = TuningSpec()


def _keys(table: Any, path: str, allowed: tuple[str, ...]) -> dict[str, Any]:
    if not isinstance(table, dict):
        raise StudyError(f"{path}: must be a table (got {type(table).__name__})")
    for key in table:
        if key not in allowed:
            raise StudyError(f"{path}.{key}: unknown key (expected one of {', '.join(allowed)})"
                             if path else f"{key}: unknown key (expected one of "
                             f"{', '.join(allowed)})")
    return table


def _number(value: Any, path: str, *, positive: bool = False, minimum: float | None = None
            ) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise StudyError(f"{path}: must be a number (got {value!r})")
    if not math.isfinite(value):
        raise StudyError(f"{path}: must be finite (got {value!r})")
    if positive and value <= 0:
        raise StudyError(f"{path}: must be > 0 (got {value!r})")
    if minimum is not None and value < minimum:
        raise StudyError(f"{path}: must be >= {minimum:g} (got {value!r})")
    return float(value)


def _vector(value: Any, path: str) -> tuple[float, float, float]:
    if not isinstance(value, list) or len(value) != 3:
        raise StudyError(f"{path}: must be a list of 3 numbers (got {value!r})")
    return tuple(_number(v, f"{path}[{i}]") for i, v in enumerate(value))  # type: ignore


def _plant(table: Any) -> PlantSpec:
    table = _keys(table, "plant", ("model", "params"))
    if "model" not in table:
        raise StudyError(f"plant.model: missing (expected one of {', '.join(PLANTS)})")
    model = table["model"]
    if model not in PLANTS:
        raise StudyError(f"plant.model: unknown model {model!r} (expected one of "
                         f"{', '.join(PLANTS)})")
    params_type = PLANTS[model].params
    fields = {f.name: f for f in dataclasses.fields(params_type)}
    values = _keys(table.get("params", {}), "plant.params", tuple(fields))
    kwargs: dict[str, Any] = {}
    for key, value in values.items():
        path = f"plant.params.{key}"
        vector = isinstance(fields[key].default, tuple)
        kwargs[key] = _vector(value, path) if vector else _number(value, path)
    params = params_type(**kwargs)
    try:
        validate(params)
    except ParameterError as err:
        raise StudyError(f"plant.params.{err}") from None
    return PlantSpec(model=model, params=params)


def _launcher(table: Any, base: Path, plant: PlantSpec) -> LauncherSpec:
    table = _keys(table, "launcher", ("preset", "impulse", "duration", "shape", "table",
                                      "table_kind", "bore_area", "offset", "position",
                                      "direction", "dispersion_deg"))
    explicit = [k for k in ("impulse", "duration", "shape", "table") if k in table]
    if "preset" in table and explicit:
        raise StudyError(f"launcher.{explicit[0]}: give either preset or an explicit pulse, "
                         "not both")
    try:
        if "preset" in table:
            if not isinstance(table["preset"], str):
                raise StudyError(f"launcher.preset: must be a string (got {table['preset']!r})")
            chosen = launcher_preset(table["preset"])
            shape_pulse, dispersion = chosen.pulse(), chosen.dispersion_deg
        else:
            shape_pulse, dispersion = _explicit_pulse(table, base), LauncherSpec.dispersion_deg
    except RecoilError as err:
        key = "preset" if "preset" in table else ("table" if "table" in table else "shape")
        raise StudyError(f"launcher.{key}: {err}") from None
    accepted = PLANTS[plant.model].launcher_keys
    for key in ("offset", "position", "direction"):
        if key in table and key not in accepted:
            takes = (f"takes launcher.{' and launcher.'.join(accepted)}" if accepted else
                     "has the launcher geometry in its plant.params")
            raise StudyError(f"launcher.{key}: does not apply to {plant.model}, which {takes}")
    offset = _number(table.get("offset", 0.0), "launcher.offset")
    position = _vector(table["position"], "launcher.position") if "position" in table else None
    direction = None
    if "direction" in table:
        direction = _vector(table["direction"], "launcher.direction")
        if math.hypot(*direction) == 0.0:
            raise StudyError("launcher.direction: must be a non-zero vector")
    if "dispersion_deg" in table:
        dispersion = _number(table["dispersion_deg"], "launcher.dispersion_deg", minimum=0.0)
    return LauncherSpec(preset=table.get("preset"), pulse=shape_pulse, offset=offset,
                        position=position, direction=direction, dispersion_deg=dispersion)


def _mount_launcher(plant: PlantSpec, launcher: LauncherSpec, table: dict[str, Any]
                    ) -> PlantSpec:
    """Plants that carry the launcher geometry as parameters take it from ``[launcher]``."""
    changes: dict[str, Any] = {}
    if plant.model == "quad3d":
        if launcher.position is not None:
            changes["launcher_position"] = launcher.position
        if launcher.direction is not None:
            changes["launcher_direction"] = launcher.direction
    elif plant.model == "rig2d" and "offset" in table:
        changes["Q"] = launcher.offset
    if not changes:
        return plant
    params = dataclasses.replace(plant.params, **changes)
    try:
        validate(params)
    except ParameterError as err:
        raise StudyError(f"launcher: {err}") from None
    return PlantSpec(model=plant.model, params=params)


def _explicit_pulse(table: dict[str, Any], base: Path) -> Pulse:
    shape = table.get("shape", "parabola")
    if shape not in PULSE_SHAPES:
        raise StudyError(f"launcher.shape: unknown shape {shape!r} (expected one of "
                         f"{', '.join(PULSE_SHAPES)})")
    if shape == "table":
        if "table" not in table or not isinstance(table["table"], str):
            raise StudyError("launcher.table: a CSV file name is required with shape = "
                             "\"table\"")
        kind = table.get("table_kind", "force")
        if kind not in ("force", "pressure"):
            raise StudyError(f"launcher.table_kind: must be \"force\" or \"pressure\" "
                             f"(got {kind!r})")
        bore = table.get("bore_area")
        bore = None if bore is None else _number(bore, "launcher.bore_area", positive=True)
        impulse = table.get("impulse")
        impulse = None if impulse is None else _number(impulse, "launcher.impulse",
                                                       positive=True)
        return pulse_from_table(base / table["table"], kind=kind, bore_area=bore,
                                impulse=impulse)
    for key in ("impulse", "duration"):
        if key not in table:
            raise StudyError(f"launcher.{key}: missing (give a preset, or impulse and "
                             "duration)")
    return pulse(shape, impulse=_number(table["impulse"], "launcher.impulse", positive=True),
                 duration=_number(table["duration"], "launcher.duration", positive=True))


def _controller(table: Any) -> ControllerSpec:
    kind = table.get("kind") if isinstance(table, dict) else None
    if kind not in CONTROLLER_KINDS:
        raise StudyError(f"controller.kind: unknown kind {kind!r} (expected one of "
                         f"{', '.join(CONTROLLER_KINDS)})")
    table = _keys(table, "controller", ("kind", "rate_hz", "gains", "saturate", "anti_windup",
                                        "preset") + DESIGN_OPTIONS[kind])
    if "rate_hz" not in table:
        raise StudyError("controller.rate_hz: missing (the controller's sample rate [Hz])")
    rate = _number(table["rate_hz"], "controller.rate_hz", positive=True)
    gains = _keys(table.get("gains", {}), "controller.gains", CONTROLLER_KINDS[kind])
    values = {k: _number(v, f"controller.gains.{k}") for k, v in gains.items()}
    flags = {}
    for key in ("saturate", "anti_windup"):
        flags[key] = table.get(key, False)
        if not isinstance(flags[key], bool):
            raise StudyError(f"controller.{key}: must be true or false (got {flags[key]!r})")
    preset = table.get("preset")
    if preset is not None:
        if kind != "pid" or preset not in THESIS_PRESETS:
            raise StudyError(f"controller.preset: unknown {kind} preset {preset!r} (expected "
                             f"one of {', '.join(THESIS_PRESETS)} with kind = \"pid\")")
        for term in ("kp_theta", "kd_theta"):
            if not values.get(term, 0.0) > 0.0:
                raise StudyError(f"controller.gains.{term}: a preset scales a positive "
                                 f"reference {term}")
    options = MappingProxyType(_design_options(kind, table))
    return ControllerSpec(kind=kind, rate_hz=rate, gains=MappingProxyType(values),
                          preset=preset, options=options, **flags)


def _design_options(kind: str, table: dict[str, Any]) -> dict[str, Any]:
    """Validate the state-feedback designs' keys: LQR weights/integral, placement poles."""
    out: dict[str, Any] = {}
    if "discrete" in table:
        if not isinstance(table["discrete"], bool):
            raise StudyError(f"controller.discrete: must be true or false "
                             f"(got {table['discrete']!r})")
        out["discrete"] = table["discrete"]
    if "weights" in table:
        weights = _keys(table["weights"], "controller.weights", ("Q", "R"))
        out["weights"] = {m: {k: _number(v, f"controller.weights.{m}.{k}", minimum=0.0)
                              for k, v in _keys(weights[m], f"controller.weights.{m}",
                                                tuple(weights[m]) if isinstance(
                                                    weights[m], dict) else ()).items()}
                          for m in weights}
    if "integral" in table:
        integral = table["integral"]
        if not isinstance(integral, list) or not all(isinstance(v, str) for v in integral):
            raise StudyError(f"controller.integral: must be a list of output names "
                             f"(got {integral!r})")
        out["integral"] = tuple(integral)
    if "horizon" in table:
        horizon = table["horizon"]
        if isinstance(horizon, bool) or not isinstance(horizon, int) or horizon < 1:
            raise StudyError(f"controller.horizon: must be a positive integer of samples "
                             f"(got {horizon!r})")
        out["horizon"] = horizon
    if "preview" in table:
        if not isinstance(table["preview"], bool):
            raise StudyError(f"controller.preview: must be true or false "
                             f"(got {table['preview']!r})")
        out["preview"] = table["preview"]
    if kind == "place":
        if "poles" not in table:
            raise StudyError("controller.poles: missing (closed-loop poles [1/s]; a complex "
                             "pole as [re, im], with its conjugate)")
        poles = table["poles"]
        if not isinstance(poles, list) or not poles:
            raise StudyError(f"controller.poles: must be a list (got {poles!r})")
        values = []
        for i, p in enumerate(poles):
            if isinstance(p, list) and len(p) == 2:
                values.append(complex(_number(p[0], f"controller.poles[{i}][0]"),
                                      _number(p[1], f"controller.poles[{i}][1]")))
            else:
                values.append(complex(_number(p, f"controller.poles[{i}]")))
        out["poles"] = tuple(values)
    return out


SCENARIO_KEYS = ("t_end", "output_dt", "initial", "shots", "burst", "trigger_jitter",
                 "reference", "sensor_noise", "sensor_delay", "seed", "recovery_tol_deg",
                 "recovery_tol_rate_deg_s", "target_distance")


def _by_state(table: Any, path: str, state_names: tuple[str, ...], **bounds: Any
              ) -> MappingProxyType:
    values = _keys(table, path, state_names)
    return MappingProxyType({k: _number(v, f"{path}.{k}", **bounds) for k, v in values.items()})


def _shot_times(table: dict[str, Any], t_end: float) -> tuple[tuple[float, ...], Any]:
    if table.get("shots") and "burst" in table:
        raise StudyError("scenario.burst: give either shots or burst, not both")
    burst = None
    if "burst" in table:
        spec = _keys(table["burst"], "scenario.burst", ("start", "count", "interval"))
        for key in ("start", "count", "interval"):
            if key not in spec:
                raise StudyError(f"scenario.burst.{key}: missing")
        start = _number(spec["start"], "scenario.burst.start", minimum=0.0)
        count = spec["count"]
        if isinstance(count, bool) or not isinstance(count, int) or count < 1:
            raise StudyError(f"scenario.burst.count: must be a positive integer (got {count!r})")
        interval = _number(spec["interval"], "scenario.burst.interval", positive=True)
        burst = MappingProxyType({"start": start, "count": count, "interval": interval})
        times = tuple(start + k * interval for k in range(count))
        if times[-1] > t_end:
            raise StudyError(f"scenario.burst: the last shot at {times[-1]:g} s is after "
                             f"t_end = {t_end:g} s")
        return times, burst
    shots = table.get("shots", list(ScenarioSpec().shots))
    if not isinstance(shots, list):
        raise StudyError(f"scenario.shots: must be a list of times in seconds (got {shots!r})")
    times = tuple(_number(s, f"scenario.shots[{i}]", minimum=0.0) for i, s in enumerate(shots))
    for i, t in enumerate(times):
        if t > t_end:
            raise StudyError(f"scenario.shots[{i}]: {t:g} s is after t_end = {t_end:g} s")
        if i and t <= times[i - 1]:
            raise StudyError(f"scenario.shots[{i}]: shot times must be in increasing order")
    return times, burst


def _scenario(table: Any, plant: PlantSpec) -> ScenarioSpec:
    table = _keys(table, "scenario", SCENARIO_KEYS)
    default = ScenarioSpec()
    t_end = _number(table.get("t_end", default.t_end), "scenario.t_end", positive=True)
    dt = _number(table.get("output_dt", default.output_dt), "scenario.output_dt",
                 positive=True)
    if dt > t_end:
        raise StudyError(f"scenario.output_dt: must not exceed t_end = {t_end:g} s "
                         f"(got {dt:g})")
    names = PLANTS[plant.model].build(plant.params).state_names()
    shots, burst = _shot_times(table, t_end)
    seed = table.get("seed", default.seed)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise StudyError(f"scenario.seed: must be a non-negative integer (got {seed!r})")

    def scalar(key: str, **bounds: Any) -> float:
        return _number(table.get(key, getattr(default, key)), f"scenario.{key}", **bounds)

    return ScenarioSpec(
        t_end=t_end, output_dt=dt, shots=shots, burst=burst, seed=seed,
        initial=_by_state(table.get("initial", {}), "scenario.initial", names),
        reference=_by_state(table.get("reference", {}), "scenario.reference",
                            tuple(n for n in ("x", "y", "z", "theta") if n in names)),
        sensor_noise=_by_state(table.get("sensor_noise", {}), "scenario.sensor_noise", names,
                               minimum=0.0),
        trigger_jitter=scalar("trigger_jitter", minimum=0.0),
        sensor_delay=scalar("sensor_delay", minimum=0.0),
        recovery_tol_deg=scalar("recovery_tol_deg", positive=True),
        recovery_tol_rate_deg_s=scalar("recovery_tol_rate_deg_s", positive=True),
        target_distance=scalar("target_distance", positive=True))


def _range(value: Any, path: str) -> tuple[float, float]:
    if not isinstance(value, list) or len(value) != 2:
        raise StudyError(f"{path}: must be [low, high] (got {value!r})")
    low, high = (_number(v, f"{path}[{i}]", positive=True) for i, v in enumerate(value))
    if not low < high:
        raise StudyError(f"{path}: low must be below high (got {value!r})")
    return low, high


def _tuning(table: Any) -> TuningSpec:
    table = _keys(table, "tuning", tuple(f.name for f in dataclasses.fields(TuningSpec)))
    default = TuningSpec()
    grid = table.get("grid", default.grid)
    if isinstance(grid, bool) or not isinstance(grid, int) or not 3 <= grid <= 400:
        raise StudyError(f"tuning.grid: must be an integer from 3 to 400 (got {grid!r})")
    loops = table.get("open_loops", list(default.open_loops))
    if not isinstance(loops, list) or any(v not in ("x", "y") for v in loops):
        raise StudyError(f"tuning.open_loops: must be a list of \"x\", \"y\" (got {loops!r})")
    method = table.get("method", default.method)
    if method not in ("exact", "thesis"):
        raise StudyError(f"tuning.method: must be \"exact\" or \"thesis\" (got {method!r})")
    wn = table.get("wn")
    return TuningSpec(
        zeta=_number(table.get("zeta", default.zeta), "tuning.zeta", positive=True),
        wn=None if wn is None else _number(wn, "tuning.wn", positive=True),
        kp_theta=_range(table["kp_theta"], "tuning.kp_theta") if "kp_theta" in table else None,
        kd_theta=_range(table["kd_theta"], "tuning.kd_theta") if "kd_theta" in table else None,
        grid=grid, open_loops=tuple(loops), method=method)


def parse_study(data: dict[str, Any], *, base: Path = Path("."), source: str = "<data>"
                ) -> Study:
    """Validate a study given as parsed TOML data.

    Parameters
    ----------
    data : dict
        Parsed TOML.
    base : pathlib.Path
        Folder that relative file names (``launcher.table``) are resolved against.
    source : str
        Where the data came from, kept in the :class:`Study`.

    Raises
    ------
    StudyError
        Naming the dotted key path and the reason.
    """
    _keys(data, "", ("plant", "launcher", "controller", "scenario", "tuning"))
    for section in ("plant", "launcher"):
        if section not in data:
            raise StudyError(f"{section}: missing section [{section}]")
    plant = _plant(data["plant"])
    launcher = _launcher(data["launcher"], base, plant)
    plant = _mount_launcher(plant, launcher, data["launcher"])
    try:
        PLANTS[plant.model].build(plant.params)
    except ParameterError as err:
        raise StudyError(f"plant.params.{err}") from None
    controller = _controller(data["controller"]) if "controller" in data else None
    scenario = _scenario(data.get("scenario", {}), plant)
    return Study(plant=plant, launcher=launcher, controller=controller, scenario=scenario,
                 source=source, tuning=_tuning(data.get("tuning", {})))


def apply_override(data: dict[str, Any], assignment: str) -> None:
    """Apply one ``--set dotted.key=value`` to parsed TOML data (value parsed as TOML).

    Values that are not valid TOML are taken as strings, so ``--set plant.model=quad3d``
    works without quotes.
    """
    key, sep, text = assignment.partition("=")
    if not sep or not key.strip():
        raise StudyError(f"--set {assignment}: expected dotted.key=value")
    try:
        value = tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        value = text
    parts = key.strip().split(".")
    node = data
    for i, part in enumerate(parts[:-1]):
        child = node.setdefault(part, {})
        if not isinstance(child, dict):
            raise StudyError(f"--set {assignment}: {'.'.join(parts[:i + 1])} is not a table")
        node = child
    node[parts[-1]] = value


def load_study(path: str | Path | None = None, overrides: tuple[str, ...] = ()) -> Study:
    """Read, override and validate a study; ``None`` means the built-in default study.

    Raises
    ------
    StudyError
        For an unreadable file, invalid TOML, or any invalid key or value.
    """
    if path is None:
        text, base, source = DEFAULT_STUDY, Path("."), "built-in default study"
    else:
        path = Path(path)
        try:
            text = path.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as err:
            raise StudyError(f"{path}: cannot read study file ({err.strerror or err})") \
                from None
        base, source = path.parent, str(path)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise StudyError(f"{source}: invalid TOML ({err})") from None
    for assignment in overrides:
        apply_override(data, assignment)
    return parse_study(data, base=base, source=source)


def build_plant(study: Study) -> PlantModel:
    """The study's plant model."""
    return PLANTS[study.plant.model].build(study.plant.params)


def build_controller(study: Study, model: PlantModel, op: OperatingPoint) -> Controller | None:
    """The study's controller around ``op`` (``None`` when the study has none).

    Raises
    ------
    StudyError
        When the design cannot be built, with the design's reason after ``controller:``.
    """
    try:
        return _design(study, model, op)
    except ControllerError as err:
        raise StudyError(f"controller: {err}") from None


def _design(study: Study, model: PlantModel, op: OperatingPoint) -> Controller | None:
    spec = study.controller
    if spec is None:
        return None
    if spec.kind == "pd":
        return quad_pd(model, op, gains=spec.gains, rate_hz=spec.rate_hz,
                       setpoint=study.scenario.reference, saturate=spec.saturate)
    opts = spec.options
    if spec.kind == "lqr":
        q, r = default_weights(model)
        weights = opts.get("weights", {})
        return lqr(model, op, Q=weights.get("Q", q), R=weights.get("R", r),
                   rate_hz=spec.rate_hz, discrete=opts.get("discrete", True),
                   integral=opts.get("integral"), saturate=spec.saturate)
    if spec.kind == "mpc":
        return mpc(model, op, rate_hz=spec.rate_hz,
                   horizon=opts.get("horizon", MPC_HORIZON.get(model.name, 60)),
                   shots=study.scenario.shots, pulse=study.launcher.pulse,
                   recoil_input=recoil_input(model, offset=study.launcher.offset),
                   preview=opts.get("preview", True), jitter=study.scenario.trigger_jitter)
    if spec.kind == "place":
        if "poles" not in opts:
            raise StudyError("controller.poles: missing (closed-loop poles [1/s] to place)")
        return place(model, op, poles=opts["poles"], rate_hz=spec.rate_hz,
                     discrete=opts.get("discrete", True), saturate=spec.saturate)
    return planar_pid(model, op, gains=controller_gains(study, model), rate_hz=spec.rate_hz,
                      setpoint=study.scenario.reference,
                      settings=PIDSettings(saturate=spec.saturate,
                                           anti_windup=spec.anti_windup))


def controller_gains(study: Study, model: PlantModel) -> dict[str, float]:
    """The gains the study's controller runs with (a preset scaled from its reference)."""
    spec = study.controller
    if spec is None or spec.preset is None:
        return dict(spec.gains) if spec else {}
    params = model.params
    inertia = getattr(params, "I", None) or getattr(params, "I1")
    reference = reference_gains(spec.gains["kp_theta"], spec.gains["kd_theta"],
                                inertia=inertia, g=params.g)
    reference.update(spec.gains)
    return preset_gains(spec.preset, reference)


def build_scenario(study: Study, model: PlantModel, op: OperatingPoint) -> Scenario:
    """The study's simulation scenario: trim state plus ``initial``, and the launcher's kick."""
    spec = study.scenario
    x0 = np.array(op.x, dtype=float)
    for name, value in spec.initial.items():
        x0[model.state_index(name)] = value
    return Scenario(t_end=spec.t_end, output_dt=spec.output_dt, x0=x0,
                    pulse=study.launcher.pulse,
                    recoil_input=recoil_input(model, offset=study.launcher.offset),
                    shots=spec.shots, trigger_jitter=spec.trigger_jitter,
                    sensor_noise=spec.sensor_noise, sensor_delay=spec.sensor_delay,
                    seed=spec.seed)


def build_judging(study: Study) -> Judging:
    """How the study's shots are judged: recovery tolerances, launcher dispersion, target."""
    spec = study.scenario
    return Judging(tol_deg=spec.recovery_tol_deg, tol_rate_deg_s=spec.recovery_tol_rate_deg_s,
                   dispersion_deg=study.launcher.dispersion_deg,
                   target_distance=spec.target_distance, seed=spec.seed)


def study_as_dict(study: Study) -> dict[str, Any]:
    """The study as resolved (every default filled in), as plain JSON-ready data."""
    def plain(value: Any) -> Any:
        if dataclasses.is_dataclass(value) and not isinstance(value, type):
            return {f.name: plain(getattr(value, f.name)) for f in dataclasses.fields(value)}
        if isinstance(value, Mapping):
            return {str(k): plain(v) for k, v in value.items()}
        if isinstance(value, (tuple, list)):
            return [plain(v) for v in value]
        if isinstance(value, complex):
            return [value.real, value.imag]
        return value

    out = plain(study)
    out["launcher"]["pulse"] = {"shape": study.launcher.pulse.shape,
                                "impulse": study.launcher.pulse.impulse,
                                "duration": study.launcher.pulse.duration,
                                "times": list(study.launcher.pulse.times),
                                "forces": list(study.launcher.pulse.forces)}
    return out


def export_params(study: Study) -> dict[str, Any]:
    """What a gain table records of its study: plant, parameters and launcher."""
    resolved = study_as_dict(study)
    launcher = resolved["launcher"]
    return {"plant": study.plant.model, "params": resolved["plant"]["params"],
            "launcher": {"preset": launcher["preset"], "shape": launcher["pulse"]["shape"],
                         "impulse": launcher["pulse"]["impulse"],
                         "duration": launcher["pulse"]["duration"],
                         "offset": launcher["offset"], "position": launcher["position"],
                         "direction": launcher["direction"]}}


DEFAULT_RATE_HZ = 250.0
MPC_HORIZON = {"planar3dof": 60, "quad3d": 40}
"""MPC horizon [samples] per plant: 0.24 s at 250 Hz covers motor lag and pre-spin."""
PLACE_MIN_ZETA = 0.7


def _place_poles_from(lqr_ctrl: Controller, rate_hz: float) -> list[complex]:
    """Placement target: the LQR's closed-loop poles with every pair damped to zeta >= 0.7."""
    extra = lqr_ctrl.gain_table().extra
    z = np.array(extra["closed_loop_poles"]["real"]) + 1j * np.array(
        extra["closed_loop_poles"]["imag"])
    poles = []
    for p in np.log(z) * rate_hz:
        if abs(p.imag) > 1e-9:
            wn = abs(p)
            zeta = max(-p.real / wn, PLACE_MIN_ZETA)
            p = complex(-zeta * wn, np.sign(p.imag) * wn * np.sqrt(1 - zeta ** 2))
        poles.append(p if abs(p.imag) > 1e-9 else complex(p.real, 0.0))
    return poles


def design_candidates(study: Study, model: PlantModel, op: OperatingPoint, *,
                      tuned: dict[str, float] | None
                      ) -> dict[str, Callable[[tuple[float, ...], float], Controller]]:
    """Every design the main job compares, as factories of (shot times [s], jitter [s]).

    The study's own controller, and for planar models the analogy-tuned PID and the thesis's
    six Fig. 5.6 configurations scaled from it; then LQR (Bryson weights), pole placement
    (the LQR's poles, pairs damped to zeta >= 0.7), and the MPC with and without preview of
    the known shots. A factory that fails fails alone.
    """
    rate = study.controller.rate_hz if study.controller else DEFAULT_RATE_HZ
    pulse = study.launcher.pulse
    b = recoil_input(model, offset=study.launcher.offset)
    horizon = MPC_HORIZON.get(model.name, 60)
    designs: dict[str, Callable[[tuple[float, ...], float], Controller]] = {}
    if study.controller is not None:
        designs[f"study-{study.controller.kind}"] = (
            lambda shots, jitter: build_controller(study, model, op))
    planar = model.name != "quad3d"
    if planar and tuned is not None:
        designs["pid-tuned"] = lambda shots, jitter: planar_pid(model, op, gains=tuned,
                                                                rate_hz=rate)
        params = model.params
        reference = reference_gains(tuned["kp_theta"], tuned["kd_theta"],
                                    inertia=getattr(params, "I", None) or params.I1,
                                    g=params.g)
        reference.update({k: v for k, v in tuned.items() if k.endswith("_y")})
        for config in THESIS_PRESETS:
            designs[config] = (lambda shots, jitter, c=config: planar_pid(
                model, op, gains=preset_gains(c, reference), rate_hz=rate))
    q, r = default_weights(model)
    designs["lqr"] = lambda shots, jitter: lqr(model, op, Q=q, R=r, rate_hz=rate)
    designs["place"] = lambda shots, jitter: place(
        model, op, rate_hz=rate, poles=_place_poles_from(lqr(model, op, Q=q, R=r,
                                                             rate_hz=rate), rate))
    designs["mpc"] = lambda shots, jitter: mpc(
        model, op, rate_hz=rate, horizon=horizon, shots=shots, pulse=pulse, recoil_input=b,
        preview=True, jitter=jitter)
    designs["mpc-no-preview"] = lambda shots, jitter: mpc(
        model, op, rate_hz=rate, horizon=horizon, shots=shots, pulse=pulse, recoil_input=b,
        preview=False)
    return designs
