"""Every malformed study exits 2 with one line naming the offending key; nothing on stdout."""

from __future__ import annotations

from pathlib import Path

import pytest

from recoilctl.cli.command_line import main

CORPUS = Path(__file__).parent / "malformed"

# file -> fragment the one-line message must contain (the dotted key path, or the cause)
EXPECTED = {
    "01_invalid_toml.toml": "invalid TOML",
    "02_unknown_top_key.toml": "vehicle: unknown key",
    "03_unknown_model.toml": "plant.model: unknown model 'hexacopter'",
    "04_negative_mass.toml": "plant.params.m: must be > 0 kg",
    "05_unknown_param.toml": "plant.params.mass: unknown key",
    "06_param_wrong_type.toml": "plant.params.I: must be a number",
    "07_nonfinite_param.toml": "plant.params.L1: must be finite",
    "08_unknown_preset.toml": "launcher.preset:",
    "09_preset_and_impulse.toml": "launcher.impulse: give either preset",
    "10_negative_impulse.toml": "launcher.impulse: must be > 0",
    "11_unknown_shape.toml": "launcher.shape: unknown shape 'triangle'",
    "12_missing_table_file.toml": "launcher.table:",
    "13_unknown_controller_kind.toml": "controller.kind: unknown kind 'fuzzy'",
    "14_negative_rate.toml": "controller.rate_hz: must be > 0",
    "15_unknown_gain.toml": "controller.gains.kp_pitch: unknown key",
    "16_gain_wrong_type.toml": "controller.gains.kp_theta: must be a number",
    "17_shot_after_end.toml": "scenario.shots[1]: 1.5 s is after t_end",
    "18_unknown_initial_state.toml": "scenario.initial.phi: unknown key",
    "19_shots_not_list.toml": "scenario.shots: must be a list",
    "20_missing_launcher.toml": "launcher: missing section",
    "21_low_thrust_to_weight.toml": "thrust-to-weight ratio is 0.468",
    "22_offset_on_wrong_plant_key.toml": "launcher.position: does not apply to planar3dof",
    "23_output_dt_exceeds_t_end.toml": "scenario.output_dt: must not exceed t_end",
    "24_plant_not_table.toml": "plant: must be a table",
    "25_zero_inertia.toml": "plant.params.I: must be > 0",
    "26_controller_without_kind.toml": "controller.kind: missing (give one of pid, pd,",
    "27_negative_station_bound.toml": "requirements.station_m: must be > 0",
    "28_unknown_requirement.toml": "requirements.station: unknown key",
}


def test_corpus_is_complete():
    assert sorted(p.name for p in CORPUS.glob("*.toml")) == sorted(EXPECTED)
    assert len(EXPECTED) >= 15


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_malformed_study_exits_2_with_one_clear_line(name, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    status = main(["linearize", str(CORPUS / name), "--json"])
    out, err = capsys.readouterr()
    assert status == 2
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("recoilctl: error: ")
    assert EXPECTED[name] in lines[0]
    assert list(tmp_path.iterdir()) == []
