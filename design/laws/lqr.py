"""Linear-quadratic regulator about trim, and the state-feedback controller it returns.

The law, with optional integrators :math:`z` of named outputs :math:`y_i`, is

.. math::
    u_k = u^* - K_x (x_k - x^*) - K_z z_k,\\qquad
    z_{k+1} = z_k + (y_{i,k} - y_i^*) / f_s

held over each sample (the integrator is a forward-Euler sum, as in the PID). By default the
gain is designed for exactly this sampled loop: discrete LQR (``control.dlqr``) on the
zero-order-hold model at ``rate_hz`` augmented with that sum, which minimises
:math:`\\sum_k \\xi_k^T Q \\xi_k + \\delta u_k^T R\\,\\delta u_k`,
:math:`\\xi = (\\delta x, z)`. The continuous design (``control.lqr`` on :math:`(A, B)`
augmented with :math:`\\dot z = C_i \\delta x + D_i \\delta u`) is the same idea for the
continuous cost; sampled at 250 Hz it loses a little phase, so it is offered for comparison.
Both are deviations from the operating point; the same ``Q``, ``R`` give nearly the same gain
in both because scaling a cost by the sample period does not change its minimiser.
"""

from __future__ import annotations

import math
from types import MappingProxyType
from typing import Any, Mapping, Sequence

import casadi as ca
import control
import numpy as np

from recoilctl.design.controller import Controller, ControllerError, sampled_law
from recoilctl.design.evaluator import Evaluator
from recoilctl.design.gains import Gain, GainTable
from recoilctl.linearize.discretize import discretize
from recoilctl.linearize.linear_model import LinearModel, linearize
from recoilctl.ocp.plants.model import PlantModel
from recoilctl.ocp.plants.signals import Signal, names
from recoilctl.ocp.plants.trim import OperatingPoint

Weights = Mapping[str, float] | np.ndarray | Sequence[Sequence[float]]

MODE_TOL = 1e-9  # modes this close to the stability boundary count as not stable
PBH_TOL = 1e-9  # relative smallest singular value below which a PBH matrix is rank deficient

BRYSON_LIMITS = {"rad": math.radians(1.0), "rad/s": math.radians(10.0), "m": 0.1}
BRYSON_THRUST = 2.0  # [N] per control channel


class StateFeedback(Controller):
    """A sampled linear state feedback about trim (LQR, pole placement), see module docstring.

    ``law(x, z) -> (u, z_dot)`` is the CasADi form of the law (used by
    :func:`recoilctl.linearize.linearize` to close the loop); each sample evaluates it and
    advances :math:`z_{k+1} = z_k + \\dot z_k / f_s`. Built by :func:`lqr` or
    :func:`recoilctl.design.laws.place.place` (through :func:`state_feedback`).

    Parameters
    ----------
    kind : str
        ``"lqr"`` or ``"place"``.
    rate_hz : float
        Sample rate [Hz].
    states, controls, internal_states : tuple of Signal
        The plant's states and controls, and the integrators ``int_<output>``.
    gain : numpy.ndarray
        ``K``: one row per control, one column per plant state then per integrator.
    law : casadi.Function
        ``(x, z) -> (u, z_dot)``.
    operating_point : OperatingPoint
        The trim the law regulates to.
    u_min, u_max : numpy.ndarray
        Actuator bounds used when ``saturate``.
    saturate : bool
        Clip commands to the bounds.
    extra : Mapping
        Design data for the gain table (weights, Riccati solution, poles), JSON-safe.
    attitude_states : tuple of str, optional
        The aimed states (the plant's :attr:`~recoilctl.ocp.plants.model.PlantModel.aim`).
    """

    def __init__(self, *, kind: str, rate_hz: float, states: tuple[Signal, ...],
                 controls: tuple[Signal, ...], internal_states: tuple[Signal, ...],
                 gain: np.ndarray, law: ca.Function, operating_point: OperatingPoint,
                 u_min: np.ndarray, u_max: np.ndarray, saturate: bool,
                 extra: Mapping[str, Any], attitude_states: tuple[str, ...] | None = None):
        super().__init__(kind=kind, rate_hz=rate_hz, states=states, controls=controls,
                         internal_states=internal_states, law=law,
                         attitude_states=attitude_states)
        self._gain = np.array(gain, dtype=float)
        self._gain.setflags(write=False)
        self.operating_point = operating_point
        self.saturate = saturate
        self.extra = MappingProxyType(dict(extra))
        xs, zs = ca.SX.sym("x", len(states)), ca.SX.sym("z", len(internal_states))
        attitude = ca.Function("trim_attitude", [xs, zs],
                               [ca.DM(self.attitude_command(np.zeros(len(states)), np.zeros(0)))])
        self._sampled = sampled_law(law, attitude, rate_hz=rate_hz, u_min=u_min, u_max=u_max,
                                    saturate=saturate)
        self._step = Evaluator(self._sampled)

    @property
    def K(self) -> np.ndarray:
        """Gain matrix, rows = controls, columns = states then integrators (read-only)."""
        return self._gain

    @property
    def gains(self) -> Mapping[str, float]:
        """Gain values by ``K[control,state]`` name."""
        return MappingProxyType(self.gain_table().values())

    def step(self, t: float, x: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Command and next integrator state for the sample at ``t`` [s] (:meth:`sampled`)."""
        u, z_next, _ = self._step(x, z)
        return u, z_next

    def sampled(self) -> ca.Function:
        """One sample: the law, saturation and the trim attitude
        (:func:`~recoilctl.design.controller.sampled_law`)."""
        return self._sampled

    def attitude_command(self, x: np.ndarray, z: np.ndarray) -> np.ndarray:
        """The trim attitude [rad]: state feedback aims where it was linearised."""
        state_names = names(self.states)
        return np.array([self.operating_point.x[state_names.index(a)]
                         for a in self.attitude_states])

    def gain_table(self) -> GainTable:
        """Every entry of ``K`` as ``K[control,state]`` in control unit per state unit."""
        columns = self.states + self.internal_states
        rows = tuple(
            Gain(f"K[{c.name},{s.name}]", float(self._gain[i, j]), _per(c.unit, s.unit),
                 s.description if s in self.internal_states
                 else f"deviation of {s.name} from trim")
            for i, c in enumerate(self.controls) for j, s in enumerate(columns))
        return GainTable(kind=self.kind, rate_hz=self.rate_hz, gains=rows,
                         operating_point=self.operating_point.as_dict(),
                         extra=dict(self.extra))


def _per(num: str, den: str) -> str:
    num = f"({num})" if "/" in num else num
    den = f"({den})" if any(c in den for c in "*/") else den
    return f"{num}/{den}"


def poles_data(poles: np.ndarray) -> dict[str, list[float]]:
    """Complex poles as JSON-safe ``{"real": [...], "imag": [...]}``, sorted."""
    p = np.asarray(poles, dtype=complex)
    p = p[np.lexsort((p.imag, p.real))]
    return {"real": p.real.tolist(), "imag": p.imag.tolist()}


def uncontrollable_modes(a: np.ndarray, b: np.ndarray, *, discrete: bool,
                         all_modes: bool = False) -> list[tuple[complex, np.ndarray]]:
    """Modes of ``a`` that ``b`` cannot move, by the PBH test.

    .. math:: \\operatorname{rank}\\,[\\lambda I - A,\\ B] < n

    Only modes that are not asymptotically stable (:math:`\\mathrm{Re}\\,\\lambda \\ge 0`, or
    :math:`|\\lambda| \\ge 1` when ``discrete``) are tested unless ``all_modes``; passing the
    test on those is stabilisability, on all modes controllability. Applied to
    :math:`(A^T, Q)` it tests detectability of :math:`(A, Q)`.

    Returns
    -------
    list of (complex, numpy.ndarray)
        Each failing (distinct) eigenvalue with an orthonormal basis :math:`W` of its left null
        space (:math:`W^H [\\lambda I - A,\\ B] \\approx 0`): the state combinations out of
        reach.
    """
    n = a.shape[0]
    scale = max(1.0, float(np.linalg.norm(np.hstack([a, b]), 2)))
    failing: list[tuple[complex, np.ndarray]] = []
    tested: list[complex] = []
    for lam in np.linalg.eigvals(a):
        margin = (1.0 - abs(lam)) if discrete else -lam.real
        if (not all_modes and margin > MODE_TOL * max(1.0, abs(lam))) or any(
                abs(lam - seen) <= PBH_TOL * scale for seen in tested):
            continue
        tested.append(lam)
        u, sv, _ = np.linalg.svd(np.hstack([lam * np.eye(n) - a, b]))
        if sv[-1] <= PBH_TOL * scale:
            failing.append((complex(lam), u[:, sv <= PBH_TOL * scale]))
    return failing


def describe_modes(modes: list[tuple[complex, np.ndarray]], signals: tuple[Signal, ...],
                   discrete: bool) -> str:
    """Failing modes as text: eigenvalue and the states their null space involves."""
    unit = "(z-plane)" if discrete else "1/s"
    parts = []
    for lam, w in modes[:3]:
        mag = np.abs(w).max(axis=1)
        involved = [s.name for s, v in zip(signals, mag) if v > 0.1 * mag.max()]
        parts.append(f"{lam.real:.4g}{lam.imag:+.4g}j {unit} involving {', '.join(involved)}")
    return "; ".join(parts)


def weight_matrix(spec: Weights, signals: tuple[Signal, ...], what: str, *, definite: bool
                  ) -> np.ndarray:
    """A quadratic weight given by name (diagonal, missing names 0) or as a full matrix.

    Checked finite, symmetric and positive (semi)definite (``definite``); ``what`` names the
    weight in the error. Every design with quadratic weights (LQR, MPC) reads them here.
    """
    n = len(signals)
    if isinstance(spec, Mapping):
        unknown = set(spec) - set(names(signals))
        if unknown:
            raise ControllerError(f"{what}: unknown name(s) {sorted(unknown)}; expected "
                                  f"{', '.join(names(signals))}")
        diag = []
        for s in signals:
            w = spec.get(s.name, 0.0)
            if (isinstance(w, bool) or not isinstance(w, (int, float, np.integer, np.floating))
                    or not math.isfinite(w)):
                raise ControllerError(f"{what}: weight on {s.name} must be a finite number "
                                      f"(got {w!r})")
            if w < 0 or (definite and w == 0):
                need = ("> 0 (it must be positive definite)" if definite
                        else ">= 0 (it must be positive semidefinite)")
                raise ControllerError(f"{what}: weight on {s.name} must be {need} (got {w!r})")
            diag.append(float(w))
        return np.diag(diag)
    m = np.asarray(spec, dtype=float)
    if m.shape != (n, n):
        raise ControllerError(f"{what} must be {n}x{n}, one row per {', '.join(names(signals))} "
                              f"(got shape {m.shape})")
    if not np.all(np.isfinite(m)) or not np.allclose(m, m.T, rtol=1e-12, atol=1e-12):
        raise ControllerError(f"{what} must be a finite symmetric matrix")
    low = float(np.linalg.eigvalsh(m).min())
    top = float(np.abs(m).max(initial=0.0))
    if (definite and low <= 1e-12 * top) or low < -1e-12 * max(1.0, top):
        kind = "positive definite" if definite else "positive semidefinite"
        raise ControllerError(f"{what} must be {kind} (smallest eigenvalue {low:.3g})")
    return (m + m.T) / 2


def open_loop(model: PlantModel, op: OperatingPoint, lin: LinearModel | None) -> LinearModel:
    """``lin`` checked against ``model`` and ``op``, or the linearisation at ``op``."""
    if op.model != model.name:
        raise ControllerError(f"operating point is for {op.model}, not {model.name}")
    if lin is None:
        return linearize(model, op)
    if lin.closed_loop or lin.plant != model.name or lin.A.shape != (model.nx, model.nx) \
            or lin.B.shape[1] != model.nu:
        raise ControllerError(f"lin must be the open-loop linearisation of {model.name}")
    return lin


def state_feedback(model: PlantModel, op: OperatingPoint, lin: LinearModel, *, kind: str,
                   gain: np.ndarray, integral: tuple[str, ...], rate_hz: float,
                   saturate: bool, extra: Mapping[str, Any]) -> StateFeedback:
    """Wrap a gain ``K`` (states, then one integrator per name in ``integral``) as a law."""
    internal = integrators(lin, integral)
    outputs = names(lin.outputs)
    index = [outputs.index(n) for n in integral]
    x = ca.SX.sym("x", model.nx)
    z = ca.SX.sym("z", len(index))
    k = ca.DM(gain)
    u = ca.DM(op.u) - k[:, :model.nx] @ (x - ca.DM(op.x)) - k[:, model.nx:] @ z
    d0 = ca.DM.zeros(model.nd)
    y_ref = np.asarray(model.h(op.x, op.u, d0, model.p), dtype=float).ravel()
    y = model.h(x, u, d0, model.p)
    z_dot = ca.vertcat(*(y[i] - y_ref[i] for i in index)) if index else ca.SX(0, 1)
    law = ca.Function("state_feedback", [x, z], [u, z_dot], ["x", "z"], ["u", "z_dot"])
    return StateFeedback(kind=kind, rate_hz=rate_hz, states=model.states,
                         controls=model.controls, internal_states=internal,
                         gain=gain, law=law, operating_point=op, u_min=model.u_min,
                         u_max=model.u_max, saturate=saturate, extra=extra,
                         attitude_states=model.aim)


def integrators(lin: LinearModel, integral: tuple[str, ...]) -> tuple[Signal, ...]:
    """Internal states ``int_<output>`` [output unit * s] for the named outputs."""
    outputs = names(lin.outputs)
    unknown = [n for n in integral if n not in outputs]
    if unknown or len(set(integral)) != len(integral):
        raise ControllerError(f"integral: {list(integral)} must be distinct outputs of "
                              f"{lin.plant} ({', '.join(outputs)})")
    units = {s.name: s.unit for s in lin.outputs}
    return tuple(Signal(f"int_{n}", f"({units[n]})*s" if "/" in units[n] else f"{units[n]}*s",
                        f"integral of the {n} error") for n in integral)


def default_weights(model: PlantModel) -> tuple[dict[str, float], dict[str, float]]:
    """Bryson's-rule weights :math:`Q_{ii} = 1/x_{i,max}^2`, :math:`R_{jj} = 1/u_{j,max}^2`.

    Allowed excursions: attitude 1 deg, attitude rate 10 deg/s, position 0.1 m
    (``BRYSON_LIMITS``, by state unit); velocities and actuator states are not weighted (the
    position weight already makes their modes detectable); 2 N of thrust per control channel
    (``BRYSON_THRUST``: one rotor pair of a planar model; one rotor of ``quad3d``, whose
    commands are squared rotor speeds, :math:`\\gamma_{max} = 2\\,\\mathrm{N} / k`).

    Returns
    -------
    (dict, dict)
        ``Q`` by state name and ``R`` by control name, for :func:`lqr`.

    Raises
    ------
    ControllerError
        For a control whose unit is neither a force nor a squared rotor speed.
    """
    q = {s.name: 1.0 / BRYSON_LIMITS[s.unit] ** 2 for s in model.states
         if s.name not in model.actuator_states and s.unit in BRYSON_LIMITS}
    r = {}
    for c in model.controls:
        if c.unit == "N":
            limit = BRYSON_THRUST
        elif c.unit == "rad^2/s^2" and hasattr(model.params, "k"):
            limit = BRYSON_THRUST / model.params.k
        else:
            raise ControllerError(f"default_weights: no thrust scale for control {c.name} "
                                  f"[{c.unit}] of {model.name}")
        r[c.name] = 1.0 / limit ** 2
    return q, r


def augmented(lin: LinearModel, integral: tuple[str, ...], *, rate_hz: float, discrete: bool
              ) -> tuple[np.ndarray, np.ndarray]:
    """The design model :math:`(A, B)` with the integrators appended (module docstring).

    Continuous: :math:`[[A, 0], [C_i, 0]]`, :math:`[[B], [D_i]]`. Discrete (ZOH at
    ``rate_hz``): :math:`[[A_d, 0], [C_i / f_s, I]]`, :math:`[[B_d], [D_i / f_s]]`.
    """
    outputs = names(lin.outputs)
    rows = [outputs.index(n) for n in integral]
    ci, di = lin.C[rows, :], lin.D[rows, :]
    ni = len(rows)
    if discrete:
        disc = discretize(lin, 1.0 / rate_hz)
        a, b = disc.Ad, disc.Bd
        ci, di, eye = ci / rate_hz, di / rate_hz, np.eye(ni)
    else:
        a, b, eye = lin.A, lin.B, np.zeros((ni, ni))
    return (np.block([[a, np.zeros((a.shape[0], ni))], [ci, eye]]), np.vstack([b, di]))


def lqr(model: PlantModel, op: OperatingPoint, *, Q: Weights, R: Weights, rate_hz: float,
        discrete: bool = True, integral: Sequence[str] | None = None,
        lin: LinearModel | None = None, saturate: bool = False) -> StateFeedback:
    """Linear-quadratic regulator about ``op``, sampled at ``rate_hz`` (module docstring).

    .. math::
        K = (R + B_d^T S B_d)^{-1} B_d^T S A_d,\\quad
        S = A_d^T S A_d - A_d^T S B_d (R + B_d^T S B_d)^{-1} B_d^T S A_d + Q

    (continuous: :math:`K = R^{-1} B^T S`, :math:`A^T S + S A - S B R^{-1} B^T S + Q = 0`).

    Parameters
    ----------
    model : PlantModel
        Nonlinear plant.
    op : OperatingPoint
        Trim point of ``model``; the regulator holds it.
    Q : Mapping[str, float] or array_like
        State weights [1/state unit^2]: a matrix over the states then the integrators, or
        diagonal weights by name (``theta``, ``int_x``; missing names weigh 0). Positive
        semidefinite, and every mode that is not stable must be weighted (detectability).
    R : Mapping[str, float] or array_like
        Control weights [1/control unit^2]: a matrix or a weight for every control by name;
        positive definite.
    rate_hz : float
        Controller sample rate [Hz], > 0.
    discrete : bool
        Design on the zero-order-hold model at ``rate_hz`` (default), else continuous.
    integral : str or sequence of str, optional
        Outputs (``"x"``, ``"y"``, ...) to integrate; states ``int_<name>`` [output unit*s].
        At hover a pitch integrator is not stabilisable (:math:`\\ddot x = -g\\theta` makes
        :math:`\\dot x + g \\int\\theta` constant) and is rejected.
    lin : LinearModel, optional
        Open-loop linearisation at ``op``, if already computed.
    saturate : bool
        Clip commands to the plant's actuator bounds.

    Returns
    -------
    StateFeedback
        Kind ``"lqr"``; ``extra`` holds ``Q``, ``R``, the Riccati solution ``S`` and the
        ``closed_loop_poles`` (z-plane when ``discrete``, with ``closed_loop_poles_s``
        :math:`= f_s \\ln z`).

    Raises
    ------
    ControllerError
        For malformed or indefinite weights, unknown names, an unstabilisable
        :math:`(A, B)` or undetectable :math:`(A, Q)` pair, or a non-positive rate.
    """
    if not (isinstance(rate_hz, (int, float)) and math.isfinite(rate_hz) and rate_hz > 0):
        raise ControllerError(f"rate_hz must be a positive number (got {rate_hz!r})")
    lin = open_loop(model, op, lin)
    integral = (integral,) if isinstance(integral, str) else tuple(integral or ())
    columns = lin.states + integrators(lin, integral)
    q = weight_matrix(Q, columns, "Q", definite=False)
    r = weight_matrix(R, lin.inputs, "R", definite=True)
    a, b = augmented(lin, integral, rate_hz=rate_hz, discrete=discrete)
    stuck = uncontrollable_modes(a, b, discrete=discrete)
    if stuck:
        raise ControllerError(f"LQR: (A, B) is not stabilisable, the inputs "
                              f"{', '.join(names(lin.inputs))} cannot move the mode(s) "
                              f"{describe_modes(stuck, columns, discrete)}")
    hidden = uncontrollable_modes(a.T, q, discrete=discrete)
    if hidden:
        raise ControllerError(f"LQR: (A, Q) is not detectable, Q does not weigh the mode(s) "
                              f"{describe_modes(hidden, columns, discrete)}")
    try:
        k, s, poles = (control.dlqr if discrete else control.lqr)(a, b, q, r)
    except (np.linalg.LinAlgError, ValueError, control.ControlArgument) as err:
        raise ControllerError(f"LQR: the Riccati equation has no stabilising solution ({err})"
                              ) from None
    extra = {"discrete": discrete, "integral": list(integral), "saturate": saturate,
             "Q": q.tolist(), "R": r.tolist(), "S": np.asarray(s).tolist(),
             "closed_loop_poles": poles_data(poles)}
    if discrete:
        extra["closed_loop_poles_s"] = poles_data(rate_hz * np.log(poles.astype(complex)))
    return state_feedback(model, op, lin, kind="lqr", gain=np.asarray(k), integral=integral,
                          rate_hz=rate_hz, saturate=saturate, extra=extra)
