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
from typing import Any, Mapping


from recoilctl.design import registry
from recoilctl.design.kind import OptionError
from recoilctl.study.distributions import Distribution, DistributionError, parse
from recoilctl.ocp.recoil.launcher import preset as launcher_preset
from recoilctl.ocp.plants.params import ParameterError, validate
from recoilctl.ocp.plants.catalog import PLANTS
from recoilctl.ocp.recoil.pulse import Pulse, RecoilError, pulse, pulse_from_table
from recoilctl.validate.requirements import NAMES as REQUIREMENTS
from recoilctl.validate.requirements import Requirements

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

DEFAULT_RATE_HZ = 250.0
"""Controller sample rate [Hz] when ``[controller]`` gives none: a common attitude-loop rate of
multirotor flight controllers, and the rate every design of the default study runs at."""
CONTROLLER_KEYS = ("kind", "rate_hz", "gains", "saturate", "anti_windup", "preset")
"""``[controller]`` keys of every kind; a kind's own settings come from its registry entry."""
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

    ``rate_hz`` defaults to :data:`DEFAULT_RATE_HZ`. ``options`` holds the kind's own settings
    (:attr:`recoilctl.design.kind.DesignKind.options`: LQR weights, placement poles, MPC
    horizon, ...), parsed.

    With ``preset`` (one of the thesis's Fig. 5.6 configurations) the gains are the SI
    reference for configuration 6, scaled by :func:`recoilctl.design.laws.presets.preset_gains`;
    reference terms not given follow :func:`~recoilctl.design.laws.presets.reference_gains`.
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
    trigger_latency : float
        Fixed delay of every shot after its command [s] (the trigger's dead time).
    reference : Mapping[str, float]
        Setpoints by state name (hover at the origin when empty) [state units].
    sensor_noise : Mapping[str, float]
        Measurement noise standard deviation by state name [state units] (an angle's: its raw
        tilt reading's).
    attitude_filter : bool
        Whether the controller sees the noisy angles through the flight controller's attitude
        estimator (:mod:`recoilctl.validate.sensing`; default) or raw.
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
    trigger_latency: float = 0.0
    reference: Mapping[str, float] = dataclasses.field(default_factory=dict)
    sensor_noise: Mapping[str, float] = dataclasses.field(default_factory=dict)
    attitude_filter: bool = True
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
class CampaignSpec:
    """``[campaign]``: a Monte Carlo campaign over the true world (thesis §5.1's precision in
    the field's spreads), :mod:`recoilctl.campaign.monte_carlo`.

    Parameters
    ----------
    samples : int
        Number of worlds.
    seed : int
        Seed of every draw (a sample's world depends on the seed and its index only).
    defaults : bool
        Draw the default spreads (:mod:`recoilctl.study.spreads`) for the keys the study does not
        name.
    draws : Mapping[str, Distribution]
        Distributions by dotted study key (:mod:`recoilctl.study.distributions`).
    """

    samples: int = 1000
    seed: int = 0
    defaults: bool = True
    draws: Mapping[str, Distribution] = dataclasses.field(
        default_factory=lambda: MappingProxyType({}))


@dataclass(frozen=True)
class Study:
    """A validated study: what to model, what kicks it, how it is controlled, what to run.

    ``launcher`` is None for a study without ``[launcher]`` (nothing fires; its scenario has
    no shots), ``controller`` None without ``[controller]``.
    """

    plant: PlantSpec
    launcher: LauncherSpec | None
    controller: ControllerSpec | None
    scenario: ScenarioSpec
    source: str
    tuning: TuningSpec = TuningSpec()
    campaign: CampaignSpec = CampaignSpec()
    requirements: Requirements = Requirements()


def _keys(table: Any, path: str, allowed: tuple[str, ...]) -> dict[str, Any]:
    if not isinstance(table, dict):
        raise StudyError(f"{path}: must be a table (got {type(table).__name__})")
    for key in table:
        if key not in allowed:
            where = f"{path}.{key}" if path else key
            expected = (f"expected one of {', '.join(allowed)}" if allowed
                        else "this table takes no keys")
            raise StudyError(f"{where}: unknown key ({expected})")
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
    changes = {param: getattr(launcher, key)
               for key, param in PLANTS[plant.model].launcher_params.items() if key in table}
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
    kind_name = table.get("kind") if isinstance(table, dict) else None
    if kind_name is None:
        raise StudyError(f"controller.kind: missing (give one of {', '.join(registry.names())})")
    try:
        kind = registry.kind(kind_name)
    except registry.UnknownKindError as err:
        raise StudyError(f"controller.kind: {err}") from None
    own = tuple(o.name for o in kind.options)
    table = _keys(table, "controller", CONTROLLER_KEYS + own)
    rate = _number(table.get("rate_hz", DEFAULT_RATE_HZ), "controller.rate_hz", positive=True)
    gains = table.get("gains", {})
    if not kind.gains and isinstance(gains, dict) and gains:
        raise StudyError(f"controller.gains.{next(iter(gains))}: kind {kind.name!r} takes no "
                         "gains (its design follows from its own settings)")
    gains = _keys(gains, "controller.gains", kind.gains)
    values = {k: _number(v, f"controller.gains.{k}") for k, v in gains.items()}
    flags = {}
    for key in ("saturate", "anti_windup"):
        flags[key] = table.get(key, False)
        if not isinstance(flags[key], bool):
            raise StudyError(f"controller.{key}: must be true or false (got {flags[key]!r})")
    preset = table.get("preset")
    if preset is not None and preset not in kind.presets:
        offer = (f"expected one of {', '.join(kind.presets)}" if kind.presets else
                 f"kind {kind.name!r} has no presets; "
                 f"{', '.join(k.name for k in registry.kinds() if k.presets)} do")
        raise StudyError(f"controller.preset: unknown {kind.name} preset {preset!r} ({offer})")
    options = {}
    for opt in kind.options:
        if opt.name not in table:
            if opt.required:
                raise StudyError(f"controller.{opt.name}: missing ({opt.doc} [{opt.unit}])")
            continue
        try:
            options[opt.name] = opt.parse(table[opt.name])
        except OptionError as err:
            raise StudyError(f"controller.{opt.name}{err.where}: {err}") from None
    return ControllerSpec(kind=kind.name, rate_hz=rate, gains=MappingProxyType(values),
                          preset=preset, options=MappingProxyType(options), **flags)


SCENARIO_KEYS = ("t_end", "output_dt", "initial", "shots", "burst", "trigger_jitter",
                 "trigger_latency",
                 "reference", "sensor_noise", "attitude_filter", "sensor_delay", "seed",
                 "recovery_tol_deg",
                 "recovery_tol_rate_deg_s", "target_distance")


def _by_state(table: Any, path: str, state_names: tuple[str, ...], **bounds: Any
              ) -> MappingProxyType:
    values = _keys(table, path, state_names)
    return MappingProxyType({k: _number(v, f"{path}.{k}", **bounds) for k, v in values.items()})


def _shot_times(table: dict[str, Any], t_end: float, default: tuple[float, ...]
                ) -> tuple[tuple[float, ...], Any]:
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
    shots = table.get("shots", list(default))
    if not isinstance(shots, list):
        raise StudyError(f"scenario.shots: must be a list of times in seconds (got {shots!r})")
    times = tuple(_number(s, f"scenario.shots[{i}]", minimum=0.0) for i, s in enumerate(shots))
    for i, t in enumerate(times):
        if t > t_end:
            raise StudyError(f"scenario.shots[{i}]: {t:g} s is after t_end = {t_end:g} s")
        if i and t <= times[i - 1]:
            raise StudyError(f"scenario.shots[{i}]: shot times must be in increasing order")
    return times, burst


def _scenario(table: Any, names: tuple[str, ...], *, armed: bool) -> ScenarioSpec:
    """``[scenario]`` of a plant with states ``names``; without a launcher (``armed`` false)
    nothing fires unless asked to."""
    table = _keys(table, "scenario", SCENARIO_KEYS)
    default = ScenarioSpec()
    t_end = _number(table.get("t_end", default.t_end), "scenario.t_end", positive=True)
    dt = _number(table.get("output_dt", default.output_dt), "scenario.output_dt",
                 positive=True)
    if dt > t_end:
        raise StudyError(f"scenario.output_dt: must not exceed t_end = {t_end:g} s "
                         f"(got {dt:g})")
    shots, burst = _shot_times(table, t_end, default.shots if armed else ())
    if shots and not armed:
        raise StudyError(f"launcher: missing section [launcher] (the scenario fires at "
                         f"{', '.join(f'{t:g}' for t in shots)} s; give a [launcher], or "
                         "scenario.shots = [] to fly without firing)")
    seed = table.get("seed", default.seed)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise StudyError(f"scenario.seed: must be a non-negative integer (got {seed!r})")
    attitude_filter = table.get("attitude_filter", default.attitude_filter)
    if not isinstance(attitude_filter, bool):
        raise StudyError(f"scenario.attitude_filter: must be true or false (got "
                         f"{attitude_filter!r})")

    def scalar(key: str, **bounds: Any) -> float:
        return _number(table.get(key, getattr(default, key)), f"scenario.{key}", **bounds)

    return ScenarioSpec(
        t_end=t_end, output_dt=dt, shots=shots, burst=burst, seed=seed,
        initial=_by_state(table.get("initial", {}), "scenario.initial", names),
        reference=_by_state(table.get("reference", {}), "scenario.reference",
                            tuple(n for n in ("x", "y", "z", "theta") if n in names)),
        sensor_noise=_by_state(table.get("sensor_noise", {}), "scenario.sensor_noise", names,
                               minimum=0.0),
        attitude_filter=attitude_filter,
        trigger_jitter=scalar("trigger_jitter", minimum=0.0),
        trigger_latency=scalar("trigger_latency", minimum=0.0),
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


def _requirements(table: Any, scenario: ScenarioSpec) -> Requirements:
    """``[requirements]``: each bound > 0; ``recovery_tol_deg`` defaults to the scenario's."""
    table = _keys(table, "requirements", REQUIREMENTS)
    default = dataclasses.replace(Requirements(), recovery_tol_deg=scenario.recovery_tol_deg)
    return Requirements(**{k: _number(table.get(k, getattr(default, k)), f"requirements.{k}",
                                      positive=True) for k in REQUIREMENTS})


def drawable_keys(plant: PlantSpec, launcher: LauncherSpec | None, states: tuple[str, ...]
                  ) -> tuple[str, ...]:
    """The study keys a campaign may draw: scalar plant parameters, the launcher's impulse,
    duration and offset, the trigger's jitter and latency, sensor noise and initial states (of
    the plant's ``states``)."""
    keys = [f"plant.params.{f.name}" for f in dataclasses.fields(plant.params)
            if not isinstance(f.default, tuple)]
    if launcher is not None:
        keys += ["launcher.impulse", "launcher.duration"]
        if "offset" in PLANTS[plant.model].launcher_keys:
            keys.append("launcher.offset")
    keys += ["scenario.trigger_jitter", "scenario.trigger_latency"]
    keys += [f"scenario.{table}.{n}" for table in ("sensor_noise", "initial") for n in states]
    return tuple(keys)


def _campaign(table: Any, plant: PlantSpec, launcher: LauncherSpec | None,
              states: tuple[str, ...]) -> CampaignSpec:
    table = _keys(table, "campaign", ("samples", "seed", "defaults")
                  + drawable_keys(plant, launcher, states))
    default = CampaignSpec()
    out: dict[str, Any] = {}
    for key in ("samples", "seed"):
        value = table.get(key, getattr(default, key))
        least = 1 if key == "samples" else 0
        if isinstance(value, bool) or not isinstance(value, int) or value < least:
            raise StudyError(f"campaign.{key}: must be an integer >= {least} (got {value!r})")
        out[key] = value
    defaults = table.get("defaults", True)
    if not isinstance(defaults, bool):
        raise StudyError(f"campaign.defaults: must be true or false (got {defaults!r})")
    draws = {}
    for key, value in table.items():
        if key in ("samples", "seed", "defaults"):
            continue
        try:
            draws[key] = parse(value)
        except DistributionError as err:
            raise StudyError(f"campaign.{key}: {err}") from None
    return CampaignSpec(defaults=defaults, draws=MappingProxyType(draws), **out)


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
    _keys(data, "", ("plant", "launcher", "controller", "scenario", "tuning", "campaign",
                     "requirements"))
    if "plant" not in data:
        raise StudyError("plant: missing section [plant]")
    plant = _plant(data["plant"])
    launcher = None
    if "launcher" in data:
        launcher = _launcher(data["launcher"], base, plant)
        plant = _mount_launcher(plant, launcher, data["launcher"])
    try:  # built once: its state names are the scenario's and the campaign's keys
        states = PLANTS[plant.model].build(plant.params).state_names()
    except ParameterError as err:
        raise StudyError(f"plant.params.{err}") from None
    controller = _controller(data["controller"]) if "controller" in data else None
    if controller is not None and not registry.kind(controller.kind).applies_to(plant.model):
        plants = registry.kind(controller.kind).plants or ()
        raise StudyError(f"controller.kind: {controller.kind} does not apply to {plant.model} "
                         f"(it designs for {', '.join(plants)})")
    scenario = _scenario(data.get("scenario", {}), states, armed=launcher is not None)
    return Study(plant=plant, launcher=launcher, controller=controller, scenario=scenario,
                 source=source, tuning=_tuning(data.get("tuning", {})),
                 campaign=_campaign(data.get("campaign", {}), plant, launcher, states),
                 requirements=_requirements(data.get("requirements", {}), scenario))


def _key_path(key: str, assignment: str) -> list[str]:
    """A dotted TOML key as its parts (quoted parts may hold dots: ``campaign."plant.m"``)."""
    try:
        node: Any = tomllib.loads(f"{key} = 0")
    except tomllib.TOMLDecodeError:
        raise StudyError(f"--set {assignment}: {key!r} is not a dotted key") from None
    parts = []
    while isinstance(node, dict):
        (part, node), = node.items()
        parts.append(part)
    return parts


def apply_override(data: dict[str, Any], assignment: str) -> tuple[str, ...]:
    """Apply one ``--set dotted.key=value`` to parsed TOML data (value parsed as TOML).

    Values that are not valid TOML are taken as strings, so ``--set plant.model=quad3d``
    works without quotes. Returns the key path that was set.
    """
    key, sep, text = assignment.partition("=")
    if not sep or not key.strip():
        raise StudyError(f"--set {assignment}: expected dotted.key=value")
    try:
        value = tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        value = text
    parts = _key_path(key.strip(), assignment)
    node = data
    for i, part in enumerate(parts[:-1]):
        child = node.setdefault(part, {})
        if not isinstance(child, dict):
            raise StudyError(f"--set {assignment}: {'.'.join(parts[:i + 1])} is not a table")
        node = child
    node[parts[-1]] = value
    return tuple(parts)


def _switch_kind(data: dict[str, Any], file_kind: Any, given: set[tuple[str, ...]]) -> None:
    """After ``--set controller.kind=...``, leave out the file's settings of the old kind.

    The file's gains, preset and settings that the new kind does not take are dropped; those
    given on the command line stay, so that a gain the user set for the new kind that it
    does not take is still reported.
    """
    table = data.get("controller")
    if not isinstance(table, dict):
        return
    try:
        new = registry.kind(table.get("kind"))
    except registry.UnknownKindError:
        return  # reported when the table is validated
    if new.name == file_kind:
        return

    def from_file(*path: str) -> bool:  # not set, nor inside a table set, on the command line
        return not any(path[:len(g)] == g for g in given)

    own = {o.name for o in new.options}
    for key in list(table):
        if key in ("kind", "rate_hz", "saturate", "anti_windup"):
            continue
        if key == "gains" and isinstance(table[key], dict):
            for name in list(table[key]):
                if name not in new.gains and from_file("controller", "gains", name):
                    del table[key][name]
        elif key == "preset" and not new.presets and from_file("controller", key):
            del table[key]
        elif key not in own and key not in ("gains", "preset") and from_file("controller", key):
            del table[key]


def load_study(path: str | Path | None = None, overrides: tuple[str, ...] = ()) -> Study:
    """Read, override and validate a study; ``None`` means the built-in default study.

    ``overrides`` are ``dotted.key=value`` assignments (:func:`apply_override`). One that
    switches ``controller.kind`` leaves out the file's controller settings the new kind does
    not take (the old kind's gains, preset and options); settings given as overrides are
    always validated.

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
    controller = data.get("controller")
    file_kind = controller.get("kind") if isinstance(controller, dict) else None
    given = {apply_override(data, assignment) for assignment in overrides}
    if ("controller", "kind") in given:
        _switch_kind(data, file_kind, given)
    return parse_study(data, base=base, source=source)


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
    if study.launcher is None:
        return out
    out["launcher"]["pulse"] = {"shape": study.launcher.pulse.shape,
                                "impulse": study.launcher.pulse.impulse,
                                "duration": study.launcher.pulse.duration,
                                "times": list(study.launcher.pulse.times),
                                "forces": list(study.launcher.pulse.forces)}
    return out
