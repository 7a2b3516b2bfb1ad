"""A gain table's kind and the gain files' ``"design"`` field: one value under two names.

The glossary calls a family of controllers a *kind* and a built controller a *design*; a
``GainTable`` holds the kind as ``kind`` while every gain file keeps writing and reading it as
``"design"``, as files have always done. The file below is written by hand in that layout.
"""

import json

import pytest

from recoilctl.design.export.c_header import to_header
from recoilctl.design.export.csv_format import from_csv, to_csv
from recoilctl.design.export.json_format import from_json, to_json
from recoilctl.design.export.toml_format import from_toml, to_toml
from recoilctl.design.gains import Gain, GainTable

FILE = json.dumps({
    "format": "recoilctl-gains", "format_version": 1, "generator": "recoilctl 0",
    "design": "pd", "rate_hz": 250.0, "study": {"model": "planar3dof"},
    "operating_point": {"model": "planar3dof", "x": {}, "u": {}, "residual": 0.0},
    "gains": [{"name": "kp_theta", "value": 0.5, "unit": "N*m/rad",
               "multiplies": "error in theta"}],
    "matrices": {}, "extra": {}})
"""A one-gain ``pd`` gain file in the layout of :mod:`recoilctl.design.export.gain_document`."""


def test_the_files_design_field_is_read_as_the_tables_kind():
    back = from_json(FILE)
    assert back.table.kind == "pd"
    assert back.table == GainTable(
        kind="pd", rate_hz=250.0,
        gains=(Gain("kp_theta", 0.5, "N*m/rad", "error in theta"),),
        operating_point={"model": "planar3dof", "x": {}, "u": {}, "residual": 0.0})


@pytest.mark.parametrize("write, read", [(to_json, from_json), (to_csv, from_csv),
                                         (to_toml, from_toml)])
def test_every_format_writes_the_kind_as_design_and_reads_it_back(write, read):
    table = from_json(FILE).table
    text = write(table, study_params={"model": "planar3dof"})
    assert "kind" not in text
    assert read(text).table.kind == "pd"


def test_the_json_file_and_the_tables_plain_data_keep_the_design_key():
    table = from_json(FILE).table
    doc = json.loads(to_json(table, study_params={"model": "planar3dof"}))
    assert {k: v for k, v in doc.items() if k != "generator"} == {
        k: v for k, v in json.loads(FILE).items() if k != "generator"}
    assert table.as_dict()["design"] == "pd" and "kind" not in table.as_dict()


def test_the_c_header_names_the_kind_in_its_comment():
    header = to_header(from_json(FILE).table, study_params={}, name="pd")
    assert 'Gain table of a "pd" design at 250.0 Hz' in header


def test_the_root_apis_old_attribute_names_still_read():
    """Scripts written against the package root before the glossary read ``table.design``
    and ``tuning.sweep``: the same values as ``kind`` and ``grid``."""
    import recoilctl as rc
    study = rc.load_study(overrides=("controller.kind=lqr",))
    model = rc.build_plant(study)
    table = rc.build_controller(study, model, rc.operating_point(model)).gain_table()
    assert table.design == table.kind == "lqr"
    from recoilctl.study.build import analogy_tuning
    pid = rc.load_study(overrides=("tuning.grid=4",))
    tuning = analogy_tuning(pid, model, rc.operating_point(model), confirm=False)
    assert tuning.sweep is tuning.grid
