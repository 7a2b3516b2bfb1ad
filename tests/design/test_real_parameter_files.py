"""Real vehicles' parameter files (``tests/data/``): each parses with the values its text holds,
a value beyond the ground station's display range imports with one warning line while one
beyond a limit the firmware enforces refuses, the unused parameters are listed by name, the
PX4 hexacopter's rotors equal the file's numbers turned from FRD to FLU by hand (and give PX4's
own moments), ArduPilot's frame numbers give ArduPilot's motor layout, and the hover check on
worked examples."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np
import pytest

from recoilctl.cli.command_line import main
from recoilctl.design.autopilot.ardupilot_params import from_ardupilot
from recoilctl.design.autopilot.parameter_files import export_design, read_parameters
from recoilctl.design.autopilot.px4_params import from_qgc, to_qgc
from recoilctl.design.autopilot.cascade import cascade
from recoilctl.design.autopilot.cascade_settings import CascadeSettings
from recoilctl.design.autopilot.ranges import (ParameterRangeError, check_firmware_limits,
                                               range_warnings)
from recoilctl.design.autopilot.vehicle_files import (hover_check, hover_comparison,
                                                      rotors_from_ardupilot, rotors_from_px4)
from recoilctl.design.gains import ExportError
from recoilctl.ocp.plants.rotors import CCW, CW
from recoilctl.ocp.plants.trim import operating_point
from recoilctl.study import load_study
from recoilctl.study.build import build_plant

DATA = Path(__file__).parents[1] / "data"
AP = DATA / "ardupilot"
X500, TD860, S500 = (AP / n for n in ("Holybro-X500v2-bdshot.param", "Hexsoon-td860.param",
                                      "Holybro-S500.param"))
IRIS, MG1 = AP / "3DR_Iris+.param", AP / "DJI_AGRAS_MG-1.param"
HEXA = DATA / "px4" / "hexa_x_6001.params"


def F32(value: float) -> float:
    """``value`` as a vehicle stores a REAL32 (and QGroundControl writes it)."""
    return float(np.float32(value))


@pytest.mark.parametrize("path, autopilot, count, some", [
    (X500, "ardupilot", 43, {"ATC_ANG_PIT_P": 21.2236, "PSC_D_ACC_I": 0.06,
                             "TKOFF_RPM_MIN": 1000.0, "MOT_THST_HOVER": 0.2905434}),
    (TD860, "ardupilot", 34, {"FRAME_CLASS": 2.0, "FRAME_TYPE": 1.0, "MOT_THST_EXPO": 0.7,
                              "PSC_D_ACC_P": 0.0185}),
    (S500, "ardupilot", 33, {"ATC_RAT_PIT_I": 0.110, "FRAME_TYPE": 1.0,
                             "MOT_THST_HOVER": 0.25}),
    (IRIS, "ardupilot", 37, {"FRAME_TYPE": 2.0, "MNT1_PITCH_MIN": -90.0,
                             "PSC_NE_VEL_P": 1.0}),
    (MG1, "ardupilot", 24, {"FRAME_CLASS": 3.0, "MOT_THST_HOVER": 0.1869573,
                            "MOT_SPIN_MIN": 0.2}),
    (HEXA, "px4", 94, {"CA_ROTOR_COUNT": 6.0, "CA_ROTOR2_PX": F32(0.43),
                       "CA_ROTOR0_KM": F32(-0.05), "MC_YAW_P": F32(2.8),
                       "SYS_AUTOSTART": 6001.0}),
])
def test_each_real_file_parses(path, autopilot, count, some):
    parsed = read_parameters(path, autopilot)
    assert len(parsed.values) == count
    assert {k: parsed.values[k] for k in some} == some
    assert parsed.other_components == ()


def test_copies_are_the_recorded_bytes():
    """Each ArduPilot file's size and line endings as SOURCE.md records them from the stored
    copy: the S500 and MG-1 files end their lines in CRLF, the X500's separates by spaces."""
    rows = re.findall(r"^\| `([^`]+\.param)` \|.*\| (\d+) \| (\w+)", (AP / "SOURCE.md")
                      .read_text(), flags=re.M)
    assert len(rows) == 5
    for name, size, ending in rows:
        raw = (AP / name).read_bytes()
        assert len(raw) == int(size), name
        assert (raw.count(b"\r\n") == raw.count(b"\n")) == (ending == "CRLF"), name
    assert b"," not in X500.read_bytes() and b"ATC_ANG_PIT_P    21.2236\n" in X500.read_bytes()
    assert "FRAME_TYPE" not in from_ardupilot(MG1.read_text()).values


def test_separators_comments_line_endings_and_byte_order_mark():
    text = ("\ufeff# a vehicle\r\nATC_ANG_PIT_P\t 6.5   # tuned by hand\r\n\r\n"
            "ATC_RAT_PIT_P,0.2\r\nFRAME_CLASS   2\r\n  MOT_THST_EXPO , 0.65\r\n#FRAME_TYPE,3\r\n")
    assert from_ardupilot(text).values == {"ATC_ANG_PIT_P": 6.5, "ATC_RAT_PIT_P": 0.2,
                                           "FRAME_CLASS": 2.0, "MOT_THST_EXPO": 0.65}
    qgc = ("# Onboard parameters for Vehicle 1\r\n#\r\n# Vehicle-Id Component-Id Name Value "
           "Type\r\n1\t1\tMC_PITCH_P\t6.5\t9\r\n1\t1\tCA_ROTOR_COUNT\t6\t6\r\n"
           "1\t154\tMC_PITCH_P\t0\t9\r\n1\t154\tMNT_MODE_IN\t4\t6\r\n")
    parsed = from_qgc(qgc)
    assert parsed.values == {"MC_PITCH_P": 6.5, "CA_ROTOR_COUNT": 6.0}
    assert parsed.other_components == ("MC_PITCH_P (component 154)",
                                       "MNT_MODE_IN (component 154)")


def _import(capsys, *argv):
    status = main(["import", *map(str, argv), "--json"])
    captured = capsys.readouterr()
    return status, (json.loads(captured.out) if status == 0 else captured.err)


def test_autotuned_x500_imports_with_a_warning_naming_it(capsys):
    """ATC_ANG_PIT_P 21.2236 (display range 3 .. 12) is flown as written: the cascade uses it,
    one warning line names it; the pitch gains used (the square-root controller's
    acceleration limit among them) and the hover parameters read are not among the unused,
    every other name is."""
    status, doc = _import(capsys, "ardupilot", X500)
    assert status == 0
    assert doc["warnings"][0] == ("ATC_ANG_PIT_P = 21.2236 is outside the documented ardupilot "
                                  "display range 3 .. 12 (kept: the firmware does not enforce "
                                  "it)")
    assert {w.split(" = ")[0] for w in doc["warnings"]} == {"ATC_ANG_PIT_P", "ATC_ANG_RLL_P",
                                                           "ATC_RAT_YAW_D"}
    gains = {g["name"]: g["value"] for g in doc["design"]["gains"]}
    assert gains["ATC_ANG_PIT_P"] == 21.2236 and gains["ATC_RAT_PIT_FLTT"] == 21.0
    used = {"ATC_ANG_PIT_P", "ATC_RAT_PIT_P", "ATC_RAT_PIT_I", "ATC_RAT_PIT_D",
            "ATC_RAT_PIT_FLTD", "ATC_RAT_PIT_FLTT", "ATC_ACC_P_MAX", "MOT_THST_HOVER",
            "MOT_SPIN_MIN"}
    names = set(from_ardupilot(X500.read_text()).values)
    assert doc["ignored"] == sorted(names - used) and len(doc["ignored"]) == 34
    assert gains["ATC_ACC_P_MAX"] == 1651.67
    model = build_plant(load_study())
    assert doc["hover"]["implied"] == pytest.approx(1.0 / model.thrust_to_weight, rel=1e-12)
    assert doc["hover"]["file_value"] == 0.2905434 and not doc["hover"]["agrees"]
    assert main(["import", "ardupilot", str(X500)]) == 0
    out = capsys.readouterr().out
    assert "warning: ATC_ANG_PIT_P = 21.2236 is outside" in out
    assert "34 parameters not used: ATC_ACC_R_MAX, ATC_ACC_Y_MAX," in out
    assert "and 26 more (--json lists them)" in out


@pytest.mark.parametrize("path, autopilot", [(X500, "ardupilot"), (TD860, "ardupilot"),
                                             (S500, "ardupilot"), (IRIS, "ardupilot"),
                                             (MG1, "ardupilot"), (HEXA, "px4")])
def test_import_of_every_real_file_ends_in_a_result_or_one_line(capsys, path, autopilot):
    """On the default (planar) study: a result, or exit 2 with one line naming why (the
    hexa- and octocopters' layouts are not the planar plant's)."""
    status, doc = _import(capsys, autopilot, path)
    assert status in (0, 2)
    if status == 2:
        assert doc.count("\n") == 1 and doc.startswith("recoilctl: error: ")


def test_firmware_limits_refuse_and_display_ranges_warn():
    with pytest.raises(ParameterRangeError, match=r"^MOT_THST_EXPO = 1\.2 is outside -1 \.\. 1: "
                       r"AP_Motors constrains it \(the ardupilot firmware's limit\)$"):
        check_firmware_limits({"ATC_ANG_PIT_P": 40.0, "MOT_THST_EXPO": 1.2}, "ardupilot")
    with pytest.raises(ParameterRangeError, match=r"^MPC_THR_HOVER = 0\.95 is outside 0\.1 "):
        check_firmware_limits({"MPC_THR_HOVER": 0.95}, "px4")
    with pytest.raises(ParameterRangeError, match=r"^FRAME_CLASS: must be an integer"):
        check_firmware_limits({"FRAME_CLASS": 2.5}, "ardupilot")
    check_firmware_limits({"MPC_THR_HOVER": 0.85, "MC_PITCHRATE_P": 0.9, "NOT_KNOWN": 1e9}, "px4")
    assert range_warnings({"MPC_THR_HOVER": 0.85, "MC_PITCHRATE_P": 0.3, "NOT_KNOWN": 1e9},
                          "px4") == ("MPC_THR_HOVER = 0.85 is outside the documented px4 "
                                     "display range 0.1 .. 0.8 (kept: the firmware does not "
                                     "enforce it)",)


def test_export_writes_a_designed_value_beyond_the_display_range_with_its_warning():
    model = build_plant(load_study())
    op = operating_point(model)
    ctrl = cascade(model, op, settings=CascadeSettings(values={"MC_PITCH_P": 13.0}),
                   rate_hz=250.0)
    out = export_design("d", ctrl.gain_table(), model, op, "px4")
    assert out.values["MC_PITCH_P"] == 13.0
    assert out.warnings == ("MC_PITCH_P = 13 is outside the documented px4 display range "
                            "0 .. 12 (kept: the firmware does not enforce it)",)
    text = out.files["d.px4.params"]
    assert f"# warning: {out.warnings[0]}\n" in text
    assert from_qgc(text).values["MC_PITCH_P"] == 13.0
    with pytest.raises(ParameterRangeError, match=r"^CA_ROTOR_COUNT = 13 is outside 0 \.\. 12"):
        to_qgc({"CA_ROTOR_COUNT": 13}, header="")
    with pytest.raises(ParameterRangeError, match=r"^MC_PITCH_P: must be a finite number"):
        to_qgc({"MC_PITCH_P": math.nan}, header="")


GAMMA_MAX = 1100.0 ** 2


def test_px4_hexa_rotors_are_the_files_numbers_in_flu():
    """6001_hexa_x's rotors, FRD (PX, PY) -> FLU (PX, -PY) by hand, KM's sign the spin, CT the
    thrust at full output; rotors 6 and 7 of the file are beyond the count and not read."""
    rotors = rotors_from_px4(read_parameters(HEXA, "px4").values, gamma_max=GAMMA_MAX)
    a = F32(0.43)
    assert [r.position for r in rotors] == [(0.0, -0.5, 0.0), (0.0, 0.5, 0.0), (a, 0.25, 0.0),
                                            (-a, -0.25, 0.0), (a, -0.25, 0.0), (-a, 0.25, 0.0)]
    assert [r.spin for r in rotors] == [CW, CCW, CW, CCW, CCW, CW]
    assert all(r.axis == (0.0, 0.0, 1.0) for r in rotors)
    assert all(r.km == F32(0.05) and r.k == 6.5 / GAMMA_MAX for r in rotors)


def test_px4_rotor_defaults_and_a_tilted_rotor_give_px4s_own_moments():
    """Fields left out take module.yaml's defaults; a tilted, raised rotor's moment and force
    at full output in FLU equal PX4's effectiveness column ``CT r x a - CT KM a`` computed in
    FRD from the file's numbers and turned to FLU."""
    (default,) = rotors_from_px4({"CA_ROTOR_COUNT": 1}, gamma_max=GAMMA_MAX)
    assert (default.position, default.axis, default.spin) == ((0.0, 0.0, 0.0), (0.0, 0.0, 1.0),
                                                              CCW)
    assert (default.k * GAMMA_MAX, default.km) == (6.5, 0.05)
    values = {"CA_ROTOR_COUNT": 1, "CA_ROTOR0_PX": 0.3, "CA_ROTOR0_PY": -0.2,
              "CA_ROTOR0_PZ": -0.1, "CA_ROTOR0_AX": 0.5, "CA_ROTOR0_AY": 0.2,
              "CA_ROTOR0_AZ": -1.0, "CA_ROTOR0_CT": 9.0, "CA_ROTOR0_KM": -0.04}
    (rotor,) = rotors_from_px4(values, gamma_max=GAMMA_MAX)
    r_frd, a_frd = np.array([0.3, -0.2, -0.1]), np.array([0.5, 0.2, -1.0])
    a_frd /= np.linalg.norm(a_frd)
    moment_frd = 9.0 * np.cross(r_frd, a_frd) - 9.0 * -0.04 * a_frd
    flu = np.diag([1.0, -1.0, -1.0])
    a = np.array(rotor.axis) / np.linalg.norm(rotor.axis)
    thrust = rotor.k * GAMMA_MAX
    moment = np.cross(rotor.position, thrust * a) - rotor.spin * rotor.km * thrust * a
    np.testing.assert_allclose(moment, flu @ moment_frd, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(thrust * a, flu @ (9.0 * a_frd), rtol=1e-12)
    for bad, why in (({"CA_ROTOR0_AZ": 0.0}, "CA_ROTOR0_AX/AY/AZ"),
                     ({"CA_ROTOR0_CT": 0.0}, "CA_ROTOR0_CT = 0"),
                     ({"CA_ROTOR_COUNT": 13}, "CA_ROTOR_COUNT = 13 is outside 0 .. 12"),
                     ({"CA_AIRFRAME": 1}, "CA_AIRFRAME = 1")):
        with pytest.raises(ExportError, match=re.escape(why)):
            rotors_from_px4({"CA_ROTOR_COUNT": 1} | bad, gamma_max=GAMMA_MAX)
    with pytest.raises(ExportError, match="^CA_ROTOR_COUNT: not in the file"):
        rotors_from_px4({}, gamma_max=GAMMA_MAX)


def _ardupilot_layout(arm, motors):
    """ArduPilot's ``add_motor(angle, yaw)``: FLU ``arm (cos a, -sin a, 0)``."""
    return ([(arm * math.cos(math.radians(a)), -arm * math.sin(math.radians(a)), 0.0)
             for a, _ in motors], [s for _, s in motors])


def test_ardupilot_frame_numbers_give_ardupilots_motor_layout():
    """TD860's FRAME_CLASS 2 / FRAME_TYPE 1 is ArduPilot's hexa X and MG-1's FRAME_CLASS 3
    (no FRAME_TYPE: X) its octa X, as ``setup_hexa_matrix``/``setup_octa_matrix`` of
    AP_MotorsMatrix.cpp (commit 0189a4b1937118d69c43b8d171f93d28b6681e8f) place the motors;
    the X500 file has no FRAME_CLASS."""
    hexa = from_ardupilot(TD860.read_text()).values
    assert (hexa["FRAME_CLASS"], hexa["FRAME_TYPE"]) == (2.0, 1.0)
    for path, motors in ((TD860, ((90, CW), (-90, CCW), (-30, CW), (150, CCW), (30, CCW),
                                  (-150, CW))),
                         (MG1, ((22.5, CW), (-157.5, CW), (67.5, CCW), (157.5, CCW),
                                (-22.5, CCW), (-112.5, CCW), (-67.5, CW), (112.5, CW)))):
        rotors = rotors_from_ardupilot(from_ardupilot(path.read_text()).values, arm=0.43)
        positions, spins = _ardupilot_layout(0.43, motors)
        np.testing.assert_allclose([r.position for r in rotors], positions, atol=1e-12)
        assert [r.spin for r in rotors] == spins
    with pytest.raises(ExportError, match="^FRAME_CLASS: not in the file"):
        rotors_from_ardupilot(from_ardupilot(X500.read_text()).values, arm=0.25)


G = 9.80665


def test_hover_check_against_ardupilots_thrust_curve_by_hand():
    """TD860 (MOT_THST_HOVER 0.185, MOT_THST_EXPO 0.7, MOT_SPIN_MIN 0.15, SPIN_MAX default
    0.95) on a 10 kg study whose six rotors give m g / 0.25 in all: hover 0.25, so more than 10 %
    from 0.185. The motor output: 0.7 t^2 + 0.3 t = 0.25 gives t = (-0.3 + sqrt(0.79)) / 1.4
    = 0.420585316, output 0.15 + 0.8 t = 0.486468252."""
    values = from_ardupilot(TD860.read_text()).values
    thrusts = [10 * G / 0.25 / 6] * 6
    check = hover_comparison(values, "ardupilot", hover_fraction=10 * G / sum(thrusts))
    assert check.implied == pytest.approx(0.25, rel=1e-15)
    assert check.output == pytest.approx(0.4864682524, rel=1e-9)
    t = (check.output - 0.15) / 0.8
    assert 0.7 * t ** 2 + 0.3 * t == pytest.approx(0.25, rel=1e-12)
    assert check.read == ("MOT_THST_HOVER", "MOT_THST_EXPO", "MOT_SPIN_MIN")
    (line,) = hover_check(values, "ardupilot", mass=10.0, g=G, thrusts=thrusts)
    assert line.startswith("MOT_THST_HOVER = 0.185 in the file, but the study's mass and thrust "
                           "imply a hover throttle of 0.25 (motor output 0.4865 through "
                           "MOT_THST_EXPO 0.7 over MOT_SPIN_MIN/MAX 0.15 .. 0.95)")
    for hover, said in ((0.2, False), (0.21, True), (0.17, False), (0.16, True)):
        notes = hover_check(values, "ardupilot", mass=1.0, g=1.0, thrusts=[1 / hover])
        assert bool(notes) == said, hover


def test_hover_check_through_px4s_thrust_model_by_hand():
    """MPC_THR_HOVER 0.5 of the hexa file against a hover of 0.4 with THR_MDL_FAC 0.3:
    0.3 s^2 + 0.7 s = 0.4 gives s = (-0.7 + sqrt(0.97)) / 0.6 = 0.474809634; with the file's
    THR_MDL_FAC 0 the signal is the thrust; a file without MPC_THR_HOVER is not checked."""
    values = read_parameters(HEXA, "px4").values
    linear = hover_comparison(values, "px4", hover_fraction=0.4)
    assert (linear.output, linear.agrees, linear.read) == (0.4, False,
                                                           ("MPC_THR_HOVER", "THR_MDL_FAC"))
    curved = hover_comparison(values | {"THR_MDL_FAC": 0.3}, "px4", hover_fraction=0.4)
    assert curved.output == pytest.approx(0.4748096336, rel=1e-9)
    assert 0.3 * curved.output ** 2 + 0.7 * curved.output == pytest.approx(0.4, rel=1e-12)
    assert hover_check(values, "px4", mass=2.0, g=G, thrusts=[2 * G / 0.52]) == ()
    assert hover_comparison({"CA_ROTOR_COUNT": 6}, "px4", hover_fraction=0.4) is None
    with pytest.raises(ParameterRangeError, match="^THR_MDL_FAC = 1.5 is outside 0 .. 1"):
        hover_comparison(values | {"THR_MDL_FAC": 1.5}, "px4", hover_fraction=0.4)


def test_a_copter_46_files_acceleration_limits_are_read_under_47s_names(capsys):
    """Holybro's S500 file (Copter 4.6's ``ATC_ACCEL_*_MAX`` in cdeg/s^2) gives the planar
    cascade's square-root controller ``ATC_ACC_P_MAX`` = ``ATC_ACCEL_P_MAX`` / 100 deg/s^2,
    and the old name is read, not ignored; the roll and yaw limits, which a pitch-only
    cascade does not use, stay ignored under their old names."""
    status, doc = _import(capsys, "ardupilot", S500)
    assert status == 0
    file_values = from_ardupilot(S500.read_text()).values
    gains = {g["name"]: g["value"] for g in doc["design"]["gains"]}
    assert gains["ATC_ACC_P_MAX"] == pytest.approx(file_values["ATC_ACCEL_P_MAX"] / 100.0,
                                                   rel=1e-12)
    assert "ATC_ACCEL_P_MAX" not in doc["ignored"]
    assert {"ATC_ACCEL_R_MAX", "ATC_ACCEL_Y_MAX"} <= set(doc["ignored"])
