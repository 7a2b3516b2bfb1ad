"""The rate loop's rate in the autopilots' files: ``recoilctl export`` writes the rate the
design runs at (PX4 ``IMU_GYRO_RATEMAX``, an INT32; ArduPilot ``SCHED_LOOP_RATE``), and
``recoilctl import`` reads a vehicle's against the study's, says when they differ, and refuses
one the firmware would clamp."""

from __future__ import annotations

import json

import pytest

from recoilctl.cli.command_line import main

LINES = {"px4": "1\t1\tIMU_GYRO_RATEMAX\t{rate}\t6", "ardupilot": "SCHED_LOOP_RATE,{rate}"}
SUFFIX = {"px4": "v.px4.params", "ardupilot": "v.ardupilot.param"}


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
@pytest.mark.parametrize("rate", [250, 200])
def test_export_writes_the_designs_loop_rate_and_import_reads_it_back(autopilot, rate,
                                                                      tmp_path, capsys):
    sets = ["--set", f"controller.rate_hz={rate}"]
    target = tmp_path / SUFFIX[autopilot]
    assert main(["export", autopilot, "--design", "lqr", "--out", str(target), *sets]) == 0
    capsys.readouterr()
    lines = target.read_text().splitlines()
    assert LINES[autopilot].format(rate=rate) in lines
    assert main(["import", autopilot, str(target), "--json", *sets]) == 0
    doc = json.loads(capsys.readouterr().out)
    name = {"px4": "IMU_GYRO_RATEMAX", "ardupilot": "SCHED_LOOP_RATE"}[autopilot]
    assert doc["loop_rate"] == {"parameter": name, "file_value": float(rate),
                                "design_value": float(rate), "agrees": True,
                                "line": f"{name} = {rate} Hz, the cascade's rate loop"}
    assert name not in doc["ignored"]


def test_a_vehicle_at_another_rate_is_said_in_one_line(tmp_path, capsys):
    path = tmp_path / "v.param"
    path.write_text("SCHED_LOOP_RATE,400\nATC_RAT_PIT_P,0.2\n")
    assert main(["import", "ardupilot", str(path)]) == 0
    out = capsys.readouterr().out
    assert ("loop rate: SCHED_LOOP_RATE = 400 Hz in the file, but the cascade runs its rate "
            "loop at 250 Hz (the study's controller.rate_hz): the vehicle's filters and "
            "integrators step at another rate") in out.splitlines()


def test_a_rate_the_scheduler_clamps_is_refused(tmp_path, capsys):
    path = tmp_path / "v.param"
    path.write_text("SCHED_LOOP_RATE,2500\n")
    assert main(["import", "ardupilot", str(path)]) == 2
    out, err = capsys.readouterr()
    assert out == "" and len(err.splitlines()) == 1 and "SCHED_LOOP_RATE" in err
