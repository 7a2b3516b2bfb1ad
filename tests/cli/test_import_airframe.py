"""``recoilctl import --airframe``: the five ArduPilot files of real vehicles and a PX4 hexa
build their own plant (its rotor count from the file) and a baseline, stable or said to be
unstable in one line with its poles."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from recoilctl.cli.command_line import main

DATA = Path(__file__).parents[1] / "data"
FILES = {  # file -> (autopilot, rotors the file's layout has)
    "ardupilot/Holybro-X500v2-bdshot.param": ("ardupilot", 4),  # no FRAME_CLASS: quad-x
    "ardupilot/Hexsoon-td860.param": ("ardupilot", 6),
    "ardupilot/Holybro-S500.param": ("ardupilot", 4),
    "ardupilot/3DR_Iris+.param": ("ardupilot", 4),
    "ardupilot/DJI_AGRAS_MG-1.param": ("ardupilot", 8),
    "px4/hexa_x_6001.params": ("px4", 6),
}


@pytest.mark.parametrize("name", sorted(FILES))
def test_each_real_file_builds_its_plant_and_a_baseline(name, capsys):
    autopilot, rotors = FILES[name]
    path = str(DATA / name)
    assert main(["import", autopilot, path, "--airframe", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["plant"] == "multirotor"
    trim = doc["design"]["operating_point"]["u"]
    assert len(trim) == rotors
    unstable = [(re, im) for re, im in doc["continuous_closed_loop_poles"] if re > 0]
    assert doc["stable"] == (not unstable)
    assert main(["import", autopilot, path, "--airframe"]) == 0
    out, err = capsys.readouterr()
    first = out.splitlines()[0]
    if doc["stable"]:
        assert first.endswith("(stable at trim)")
    else:
        re, im = max(unstable)
        assert "UNSTABLE at trim: poles " in first and f"{round(re, 3):g}" in first
    if name.endswith("X500v2-bdshot.param"):
        assert "has no FRAME_CLASS: the plant keeps the study's multirotor layout" in err
    if doc["hover"] is not None:
        # the hover check is said once, on the report's own line
        assert (out + err).count(doc["hover"]["line"]) == 1
        assert f"hover: {doc['hover']['line']}" in out


def test_without_airframe_the_studys_plant_is_kept(capsys):
    """The old contract: no --airframe, the (default) study's plant, whose four rotors the
    hexa's file does not describe: one line, exit 2."""
    path = str(DATA / "px4" / "hexa_x_6001.params")
    assert main(["import", "px4", path, "--json"]) == 2
    out, err = capsys.readouterr()
    assert out == "" and err == ("recoilctl: error: CA_ROTOR_COUNT 6 does not match the "
                                 "airframe's 4 rotors\n")
