"""What an autopilot's normalised torque and thrust do to the airframe: the rotor geometry, the
autopilot's allocation (PX4) or motor mixer (ArduPilot), and the wrench per normalised command.

Both autopilots end their rate loop in a dimensionless command: torque set-points in about
``-1 .. 1`` per axis and a collective thrust in ``0 .. 1``. How many newton-metres one unit is
depends on the airframe and on how the autopilot normalises its mixing. This module computes it
from the sources (no code copied):

**PX4** (``src/modules/control_allocator``, PX4-Autopilot; files read at
``ActuatorEffectiveness/ActuatorEffectivenessRotors.cpp`` @ 03815cac1b8f and
``ControlAllocation/ControlAllocationPseudoInverse.cpp`` @ 0950bb81abbf). Rotor ``i`` at
position :math:`r_i` (``CA_ROTORn_PX/PY/PZ``, FRD body axes [m]) with unit axis :math:`a_i`
(upwards: :math:`(0, 0, -1)`), thrust coefficient :math:`C_{T,i}` (``CA_ROTORn_CT``, the thrust
[N] at full output) and moment ratio :math:`k_{M,i}` (``CA_ROTORn_KM``, positive for a CCW
rotor) contributes the effectiveness column

.. math::
    B_{:,i} = \\begin{bmatrix} C_{T,i}\\, r_i \\times a_i - C_{T,i} k_{M,i} a_i \\\\
                              C_{T,i}\\, a_i \\end{bmatrix}

(rows: roll, pitch, yaw moment, then force x, y, z). The mix is the pseudo-inverse
:math:`M = B^{+}`; for a multirotor its columns are normalised: roll and pitch share the scale
:math:`s_{rp} = \\sqrt{\\max(\\|M_{:,0}\\|^2, \\|M_{:,1}\\|^2) / (n/2)}`, yaw has
:math:`s_y = \\max_i M_{i,2}`, and the three force columns share the mean over the rotors of
:math:`\\|M_{i,3:6}\\|`. The actuator set-points are :math:`u = (M / s)\\, c` for the control
vector :math:`c` = (torque set-point, thrust set-point). Entries below 1e-3 that PX4 zeroes
are kept (they only arise from round-off on the airframes here).

**ArduPilot** (``libraries/AP_Motors/AP_MotorsMatrix.cpp``, ArduPilot master as indexed,
``add_motor``/``normalise_rpy_factors``). A motor at angle :math:`\\alpha` gets the roll factor
:math:`\\cos(\\alpha + 90°)`, the pitch factor :math:`\\cos\\alpha` and yaw factor :math:`\\pm 1`
(CCW/CW); each factor set is scaled so that its largest magnitude is 0.5. The motor thrust
fraction is ``throttle + roll * f_r + pitch * f_p + yaw * f_y`` (``output_armed_stabilizing``,
compensation gain 1: no battery-voltage scaling, sea-level air density), and the thrust curve
(``MOT_THST_EXPO`` between ``MOT_SPIN_MIN`` and ``MOT_SPIN_MAX``) is taken to linearise the
propulsion exactly, so that a motor's thrust is that fraction of its thrust at ``MOT_SPIN_MAX``.
The frames here are ``FRAME_CLASS`` 1 (quad) with ``FRAME_TYPE`` 1 (X) or 0 (plus).

**The plant side.** The airframe's true geometry and thrust turn motor thrusts into the plant's
wrench (total thrust and torques in the plant's own axes), and the plant's exact mixer turns a
wrench into its inputs. :func:`wrench_matrix` returns the matrix :math:`W` with
``wrench = W @ (thrust_n, torque_n...)`` for the autopilot's commands; with matching parameters
it is diagonal (one newton-metre scale :math:`G_\\tau` per axis, one newton scale for thrust).

Assumptions, per plant: ``planar3dof``/``planar6dof`` are the pitch plane of a quadcopter X
whose front pair sits ``L2`` ahead of and rear pair ``L1`` behind the centre of mass, each pair
the plant's ``F2``/``F1`` split equally, a rotor's full thrust half of ``f_max``, its lateral
offset :data:`PLANAR_ROLL_ARM` (PX4 takes the larger of the roll and pitch columns, so this only
has to exceed the pitch arm) and its moment ratio :data:`MOMENT_RATIO`. ``quad3d`` is its own
"+" airframe (rotor 1 on the left arm, 2 front, 3 right, 4 rear, ``L`` out, full thrust
``k * gamma_max``, moment ratio ``b / k``). ArduPilot's plus frame spins its left/right motors
CCW, quad3d's Eq. (2.28) spins them CW: the vehicle flown is taken with ArduPilot's propeller
directions (a mirror image, which changes nothing but the sign of the yaw-torque map).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from recoilctl.design.controller import ControllerError
from recoilctl.ocp.plants.model import PlantModel

AUTOPILOTS = ("px4", "ardupilot")
PLANTS = ("planar3dof", "planar6dof", "quad3d")
"""Plants whose airframe is known here."""
PLANAR_ROLL_ARM = 0.22
"""Lateral rotor offset [m] of the planar plants' quadcopter: the PX4 SITL iris's front rotors
(Tools/sitl_gazebo/models/iris/iris.sdf, 0.22 m); it does not change the pitch scale."""
MOMENT_RATIO = 0.06
"""Rotor drag-torque to thrust ratio [m] of the planar plants: the iris momentConstant."""


@dataclass(frozen=True)
class Rotor:
    """One rotor in PX4's terms: FRD position [m], moment ratio [m] (+: CCW), thrust [N] at full
    output (``CA_ROTORn_CT``)."""

    px: float
    py: float
    km: float
    ct: float
    pz: float = 0.0


@dataclass(frozen=True)
class Airframe:
    """The airframe a cascade runs on.

    Parameters
    ----------
    plant : str
        Plant model name.
    axes : tuple of str
        The cascade's axes (``("pitch",)`` in the plane, ``("roll", "pitch", "yaw")``).
    signs : tuple of float
        Per axis, the sign that turns the plant's angle convention into the autopilot's FRD
        one (quad3d's pitch and yaw are about body +y left and +z up: -1).
    rotors : tuple of Rotor
        The true rotors (positions, moment ratios, full thrusts), in PX4's order.
    rotor_inputs : numpy.ndarray
        ``(nu, n_rotors)``: the plant's inputs per newton of each rotor's thrust.
    mixer : numpy.ndarray
        ``(n_wrench, nu)``: the plant's wrench (thrust [N], then a torque [N m] per axis in the
        plant's convention) per input.
    ardupilot_frame : tuple of int
        ``(FRAME_CLASS, FRAME_TYPE)`` of the same airframe.
    ardupilot_motors : tuple of int
        Rotor index (PX4 order) of ArduPilot's motor 1, 2, ...
    """

    plant: str
    axes: tuple[str, ...]
    signs: tuple[float, ...]
    rotors: tuple[Rotor, ...]
    rotor_inputs: np.ndarray
    mixer: np.ndarray
    ardupilot_frame: tuple[int, int]
    ardupilot_motors: tuple[int, ...]

    def px4_parameters(self) -> dict[str, float]:
        """``CA_ROTOR_COUNT`` and every rotor's ``CA_ROTORn_PX/PY/KM/CT`` of this airframe."""
        out: dict[str, float] = {"CA_ROTOR_COUNT": len(self.rotors)}
        for i, r in enumerate(self.rotors):
            out.update({f"CA_ROTOR{i}_PX": r.px, f"CA_ROTOR{i}_PY": r.py,
                        f"CA_ROTOR{i}_KM": r.km, f"CA_ROTOR{i}_CT": r.ct})
        return out


def airframe(model: PlantModel) -> Airframe:
    """The airframe of ``model`` (module docstring for what is assumed).

    Raises
    ------
    ControllerError
        For a plant whose airframe is not known here.
    """
    p = model.params
    if model.name in ("planar3dof", "planar6dof"):
        l1, l2, ct, b = float(p.L1), float(p.L2), float(p.f_max) / 2, PLANAR_ROLL_ARM
        # PX4's quad X order: front right, rear left, front left, rear right.
        rotors = (Rotor(l2, b, MOMENT_RATIO, ct), Rotor(-l1, -b, MOMENT_RATIO, ct),
                  Rotor(l2, -b, -MOMENT_RATIO, ct), Rotor(-l1, b, -MOMENT_RATIO, ct))
        inputs = np.array([[0.0, 1.0, 0.0, 1.0], [1.0, 0.0, 1.0, 0.0]])  # F1 rear, F2 front
        mixer = np.array([[1.0, 1.0], [-l1, l2]])
        return Airframe(model.name, ("pitch",), (1.0,), rotors, inputs, mixer, (1, 1),
                        (0, 1, 2, 3))
    if model.name == "quad3d":
        arm, k, ratio = float(p.L), float(p.k), float(p.b) / float(p.k)
        ct = k * float(p.gamma_max)
        rotors = (Rotor(0.0, -arm, -ratio, ct), Rotor(arm, 0.0, ratio, ct),
                  Rotor(0.0, arm, -ratio, ct), Rotor(-arm, 0.0, ratio, ct))
        mixer = np.array([[k, k, k, k], [arm * k, 0.0, -arm * k, 0.0],
                          [0.0, -arm * k, 0.0, arm * k], [p.b, -p.b, p.b, -p.b]])
        # ArduPilot plus: motor 1 right, 2 left, 3 front, 4 back.
        return Airframe(model.name, ("roll", "pitch", "yaw"), (1.0, -1.0, -1.0), rotors,
                        np.eye(4) / k, mixer, (1, 0), (2, 0, 1, 3))
    raise ControllerError(f"the autopilot cascade knows the airframes of {', '.join(PLANTS)}, "
                          f"not {model.name}")


def px4_effectiveness(rotors: tuple[Rotor, ...]) -> np.ndarray:
    """PX4's 6 x n effectiveness matrix :math:`B` of ``rotors`` (module docstring)."""
    cols = []
    for r in rotors:
        axis = np.array([0.0, 0.0, -1.0])
        pos = np.array([r.px, r.py, r.pz])
        cols.append(np.r_[r.ct * np.cross(pos, axis) - r.ct * r.km * axis, r.ct * axis])
    return np.array(cols).T


def px4_normalised_mix(rotors: tuple[Rotor, ...]) -> tuple[np.ndarray, np.ndarray]:
    """PX4's normalised mix :math:`M / s` (n x 6) and the scales :math:`s` (6).

    .. math::
        s_{0} = s_{1} = \\sqrt{\\frac{\\max(\\|M_{:,0}\\|^2, \\|M_{:,1}\\|^2)}{n/2}},\\quad
        s_2 = \\max_i M_{i,2},\\quad
        s_{3..5} = \\frac{1}{n_T} \\sum_{i} \\|M_{i,3:6}\\|
    """
    mix = np.linalg.pinv(px4_effectiveness(rotors))
    n = len(rotors)
    scale = np.ones(6)
    scale[0] = scale[1] = math.sqrt(max(mix[:, 0] @ mix[:, 0], mix[:, 1] @ mix[:, 1]) / (n / 2))
    scale[2] = float(np.max(mix[:, 2]))
    norms = np.linalg.norm(mix[:, 3:6], axis=1)
    thrusting = norms > np.finfo(np.float32).eps
    if np.any(thrusting):
        scale[3:6] = float(np.sum(norms) / np.count_nonzero(thrusting))
    scale[scale <= np.finfo(np.float32).eps] = 1.0
    return mix / scale, scale


def ardupilot_factors(frame_class: int, frame_type: int) -> np.ndarray:
    """``(n_motors, 3)`` roll, pitch, yaw factors of an ArduPilot frame, normalised to 0.5.

    Only the quad (``FRAME_CLASS`` 1) plus (``FRAME_TYPE`` 0) and X (1) frames: motors at
    90, -90, 0, 180 deg (yaw CCW, CCW, CW, CW) and 45, -135, -45, 135 deg (CCW, CCW, CW, CW).
    """
    frames = {(1, 0): ((90, 1), (-90, 1), (0, -1), (180, -1)),
              (1, 1): ((45, 1), (-135, 1), (-45, -1), (135, -1))}
    if (frame_class, frame_type) not in frames:
        raise ControllerError(f"FRAME_CLASS {frame_class}, FRAME_TYPE {frame_type}: only the "
                              "quad plus (1, 0) and X (1, 1) frames are modelled")
    raw = np.array([[math.cos(math.radians(a + 90)), math.cos(math.radians(a)), float(y)]
                    for a, y in frames[frame_class, frame_type]])
    raw[np.abs(raw) < 1e-12] = 0.0
    return 0.5 * raw / np.max(np.abs(raw), axis=0)


def _plant_wrench(frame: Airframe, thrusts: np.ndarray) -> np.ndarray:
    """The plant's wrench from rotor thrusts [N] through its own inputs and mixer."""
    return frame.mixer @ (frame.rotor_inputs @ thrusts)


def wrench_matrix(frame: Airframe, autopilot: str, *,
                  px4_rotors: tuple[Rotor, ...] | None = None,
                  ardupilot_frame: tuple[int, int] | None = None) -> np.ndarray:
    """:math:`W`: the plant's wrench per normalised command ``(thrust, torque per axis)``.

    Parameters
    ----------
    frame : Airframe
        The true airframe.
    autopilot : str
        ``"px4"`` or ``"ardupilot"``.
    px4_rotors : tuple of Rotor, optional
        The rotors PX4's parameters describe (default the true ones).
    ardupilot_frame : (int, int), optional
        ``(FRAME_CLASS, FRAME_TYPE)`` ArduPilot mixes for (default the airframe's).

    Returns
    -------
    numpy.ndarray
        ``(1 + n_axes, 1 + n_axes)``; column 0 per unit collective thrust, then per unit
        torque set-point of each axis in the plant's sign convention.
    """
    n_axes = len(frame.axes)
    index = {"roll": 0, "pitch": 1, "yaw": 2}
    out = np.zeros((1 + n_axes, 1 + n_axes))
    if autopilot == "px4":
        mix, _ = px4_normalised_mix(px4_rotors or frame.rotors)
        if len(mix) != len(frame.rotors):
            raise ControllerError(f"CA_ROTOR_COUNT {len(mix)} does not match the airframe's "
                                  f"{len(frame.rotors)} rotors")
        ct = np.array([r.ct for r in frame.rotors])
        controls = [np.r_[np.zeros(5), -1.0]]
        for axis, sign in zip(frame.axes, frame.signs):
            c = np.zeros(6)
            c[index[axis]] = sign
            controls.append(c)
        for j, c in enumerate(controls):
            out[:, j] = _plant_wrench(frame, ct * (mix @ c))
        return out
    if autopilot == "ardupilot":
        cls, typ = ardupilot_frame or frame.ardupilot_frame
        factors = ardupilot_factors(cls, typ)
        if len(factors) != len(frame.rotors):
            raise ControllerError(f"FRAME_CLASS {cls} has {len(factors)} motors, the airframe "
                                  f"{len(frame.rotors)}")
        f_max = np.array([frame.rotors[i].ct for i in frame.ardupilot_motors])
        # Motor m drives rotor ardupilot_motors[m]; its yaw torque follows the frame's sense.
        placed = np.zeros((len(frame.rotors), len(factors)))
        placed[list(frame.ardupilot_motors), np.arange(len(factors))] = 1.0
        columns = [np.ones(len(factors))]
        for axis, sign in zip(frame.axes, frame.signs):
            columns.append(sign * factors[:, index[axis]])
        for j, fraction in enumerate(columns):
            thrusts = placed @ (f_max * fraction)
            wrench = _plant_wrench(frame, thrusts)
            if "yaw" in frame.axes:
                # The frame's propeller directions (module docstring): |k_M| with its sense.
                ratio = np.abs([frame.rotors[i].km for i in frame.ardupilot_motors])
                frd_yaw = float(np.sum(ratio * np.sign(factors[:, 2]) * f_max * fraction))
                wrench[1 + frame.axes.index("yaw")] = (
                    frame.signs[frame.axes.index("yaw")] * frd_yaw)
            out[:, j] = wrench
        return out
    raise ControllerError(f"autopilot must be one of {', '.join(AUTOPILOTS)} (got "
                          f"{autopilot!r})")


def torque_scales(w: np.ndarray) -> np.ndarray:
    """Per axis :math:`G_\\tau` [N m per unit torque set-point]: the diagonal of ``W``'s torque
    block."""
    return np.diag(w)[1:].copy()


def decoupled(w: np.ndarray, *, rtol: float = 1e-9) -> bool:
    """Whether ``W`` is diagonal (each command moves only its own axis) to ``rtol``."""
    off = w - np.diag(np.diag(w))
    return bool(np.max(np.abs(off)) <= rtol * np.max(np.abs(np.diag(w))))


def rotors_from_parameters(values: Mapping[str, Any], frame: Airframe) -> tuple[Rotor, ...]:
    """The rotors that ``CA_ROTOR_COUNT`` and ``CA_ROTORn_*`` in ``values`` describe; rotors
    or fields not given are the airframe's, and PX4's defaults (``CT`` 6.5, ``KM`` 0.05) do not
    apply: a file that sets some rotor fields is completed from the plant."""
    count = int(values.get("CA_ROTOR_COUNT", len(frame.rotors)))
    out = []
    for i in range(count):
        base = frame.rotors[i] if i < len(frame.rotors) else Rotor(0.0, 0.0, 0.0, 0.0)
        out.append(Rotor(px=float(values.get(f"CA_ROTOR{i}_PX", base.px)),
                         py=float(values.get(f"CA_ROTOR{i}_PY", base.py)),
                         km=float(values.get(f"CA_ROTOR{i}_KM", base.km)),
                         ct=float(values.get(f"CA_ROTOR{i}_CT", base.ct)),
                         pz=float(values.get(f"CA_ROTOR{i}_PZ", base.pz))))
    return tuple(out)
