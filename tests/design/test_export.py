"""Gain-table exports: every format read back rebuilds the same controller, the C header
compiles and holds the values, writes are atomic."""

import csv
import dataclasses
import io
import json
import math
import os
import shutil
import subprocess
import tomllib
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from recoilctl.design import export
from recoilctl.design.export import (ExportError, export_all, from_csv, from_json, from_toml,
                                     gain_matrices, read_csv, read_json, read_toml, rebuild, to_csv,
                                     to_header, to_json, to_toml, write_header, write_json)
from recoilctl.design.gains import Gain, GainTable
from recoilctl.ocp.plants.trim import operating_point
from recoilctl.study.build import build_controller, build_plant
from recoilctl.study import load_study

STUDIES = Path(__file__).resolve().parents[1] / "cli" / "studies"
OVERRIDES = {
    "pid": (None, ()),
    "pd": (STUDIES / "quad3d_pd.toml", ()),
    "lqr": (None, ("controller.gains={}", "controller.kind=lqr", 'controller.integral=["x"]',
                   "controller.weights={Q={theta=3283, x=100, y=100, int_x=10}, "
                   "R={F1=0.25, F2=0.25}}")),
    "place": (None, ("controller.gains={}", "controller.kind=place",
                     "controller.poles=[-50, -50, -12, -12, [-4, 3], [-4, -3], -2, -2.5]")),
}
READERS = {"json": read_json, "csv": read_csv, "toml": read_toml}


def plain_study(study):
    """The study's parameters as the run hands them to the exporter."""
    def plain(v):
        return list(v) if isinstance(v, tuple) else v
    params = study.plant.params
    launcher = study.launcher
    return {"plant": study.plant.model,
            "params": {f.name: plain(getattr(params, f.name))
                       for f in dataclasses.fields(params)},
            "launcher": {"preset": launcher.preset, "shape": launcher.pulse.shape,
                         "impulse": launcher.pulse.impulse,
                         "duration": launcher.pulse.duration, "offset": launcher.offset,
                         "position": plain(launcher.position),
                         "direction": plain(launcher.direction)}}


@pytest.fixture(scope="module")
def designs():
    out = {}
    for kind, (path, overrides) in OVERRIDES.items():
        study = load_study(path, overrides)
        model = build_plant(study)
        op = operating_point(model)
        ctrl = build_controller(study, model, op)
        assert ctrl.kind == kind
        out[kind] = (model, op, ctrl, plain_study(study))
    return out


def random_samples(model, op, ctrl, count=20, seed=1):
    rng = np.random.default_rng(seed)
    for _ in range(count):
        x = op.x + rng.normal(scale=0.1, size=model.nx)
        z = rng.normal(scale=0.1, size=len(ctrl.internal_states))
        yield float(rng.uniform(0, 2)), x, z


def assert_same_commands(model, op, original, rebuilt):
    for t, x, z in random_samples(model, op, original):
        u0, z0 = original.step(t, x, z)
        u1, z1 = rebuilt.step(t, x, z)
        np.testing.assert_array_equal(u1, u0)
        np.testing.assert_array_equal(z1, z0)
    original.reset()
    rebuilt.reset()
    for t, x, _ in random_samples(model, op, original, seed=2):
        np.testing.assert_array_equal(rebuilt(t, x), original(t, x))
    np.testing.assert_array_equal(rebuilt.internal, original.internal)


@pytest.mark.parametrize("fmt", ["json", "csv", "toml"])
@pytest.mark.parametrize("kind", ["pid", "pd", "lqr", "place"])
def test_read_back_rebuilds_an_identical_controller(designs, tmp_path, kind, fmt):
    model, op, ctrl, params = designs[kind]
    paths = export_all(ctrl, tmp_path, name=kind, study_params=params)
    assert {p.name for p in tmp_path.iterdir()} == {f"{kind}{s}" for s in
                                                   (".json", ".csv", ".toml", ".h")}
    back = READERS[fmt](paths[fmt])
    assert back.table == ctrl.gain_table()
    assert back.study_params == params
    rebuilt = rebuild(back.table, model)
    assert type(rebuilt) is type(ctrl) and rebuilt.kind == kind
    assert rebuilt.gain_table() == ctrl.gain_table()
    assert_same_commands(model, op, ctrl, rebuilt)


def test_rebuild_checks_the_operating_point(designs):
    model, op, ctrl, _ = designs["lqr"]
    table = ctrl.gain_table()
    assert rebuild(table, model, op).gain_table() == table
    moved = dataclasses.replace(op, x=op.x + 1e-3)
    with pytest.raises(ExportError, match="operating point differs"):
        rebuild(table, model, moved)
    quad, quad_op, _, _ = designs["pd"]
    with pytest.raises(ExportError, match="is for 'planar3dof', not quad3d"):
        rebuild(table, quad, quad_op)
    with pytest.raises(ExportError, match="analytic launcher pulse"):
        rebuild(dataclasses.replace(table, kind="mpc"), model)


@pytest.mark.parametrize("kind", ["lqr", "place"])
def test_state_feedback_exports_the_full_matrix_with_names(designs, kind):
    _, _, ctrl, params = designs[kind]
    rows = [c.name for c in ctrl.controls]
    cols = [s.name for s in ctrl.states + ctrl.internal_states]
    for doc in (json.loads(to_json(ctrl, study_params=params)),
                tomllib.loads(to_toml(ctrl, study_params=params))):
        matrix = doc["matrices"]["K"]
        assert matrix["rows"] == rows and matrix["cols"] == cols
        np.testing.assert_array_equal(np.array(matrix["values"]), ctrl.K)
    assert cols[-1:] == (["int_x"] if kind == "lqr" else ["F2_act"])


def test_csv_is_plain_csv_under_key_value_comments(designs):
    _, _, ctrl, params = designs["pid"]
    text = to_csv(ctrl, study_params=params)
    header = [line for line in text.splitlines() if line.startswith("#")]
    for line in ("# design = \"pid\"", "# rate_hz = 250.0", "# study.plant = \"planar3dof\"",
                 "# study.params.m = 2.18", "# operating_point.x.theta = 0.0",
                 "# extra.anti_windup = false"):
        assert line in header
    rows = list(csv.DictReader(io.StringIO("\n".join(text.splitlines()[len(header):]))))
    table = ctrl.gain_table()
    assert [r["name"] for r in rows] == [g.name for g in table.gains]
    assert [float(r["value"]) for r in rows] == [g.value for g in table.gains]
    assert rows[0]["unit"] == "N*m/rad" and rows[0]["multiplies"] == "error in theta"


def compile_and_run(directory, headers, body):
    """Compile a main that includes ``headers`` (strict warnings) and return its output."""
    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        pytest.skip("no C compiler")
    source = directory / "main.c"
    source.write_text("#include <stdio.h>\n" + "".join(f'#include "{h.name}"\n' for h in headers)
                      + "int main(void) {\n" + body + "\n    return 0;\n}\n")
    program = directory / "main"
    build = subprocess.run([cc, "-std=c99", "-Wall", "-Wextra", "-pedantic", "-Werror",
                            "-I", str(directory), str(source), "-o", str(program), "-lm"],
                           capture_output=True, text=True)
    assert build.returncode == 0, build.stderr
    return subprocess.run([str(program)], capture_output=True, text=True,
                          check=True).stdout.split()


@pytest.mark.parametrize("ctype, digits, rtol", [("float", 9, 1e-7), ("double", 17, 0.0)])
@pytest.mark.parametrize("kind", ["lqr", "place"])
def test_header_matrix_compiles_with_its_dimensions_and_values(designs, tmp_path, kind, ctype,
                                                               digits, rtol):
    _, op, ctrl, params = designs[kind]
    header = write_header(ctrl, tmp_path / f"{kind}.h", study_params=params, ctype=ctype)
    text = header.read_text()
    assert "/* K: rows: F1, F2; cols: x, y, theta," in text
    out = compile_and_run(tmp_path, [header], "\n".join(
        f'    printf("%d\\n", (int){e});' for e in
        ("K_ROWS", "K_COLS", "(sizeof K / sizeof K[0])", "(sizeof K[0] / sizeof K[0][0])",
         "NX", "NU")) + f'\n    printf("%.{digits}g %.{digits}g %.{digits}g %.{digits}g\\n", '
        "(double)K[0][2], (double)K[1][5], (double)u_trim[1], (double)RATE_HZ);")
    nu, nk = ctrl.K.shape
    assert [int(v) for v in out[:6]] == [nu, nk, nu, nk, len(op.x), len(op.u)]
    np.testing.assert_allclose([float(v) for v in out[6:]],
                               [ctrl.K[0, 2], ctrl.K[1, 5], op.u[1], 250.0], rtol=rtol, atol=0)


@pytest.mark.parametrize("kind", ["pid", "pd"])
def test_header_scalar_gains_and_trim(designs, tmp_path, kind):
    _, op, ctrl, params = designs[kind]
    table = ctrl.gain_table()
    paths = export_all(ctrl, tmp_path, name=kind, study_params=params, ctype="double")
    gain = table.gains[0].name
    assert f"static const double {gain} = " in paths["h"].read_text()
    out = compile_and_run(tmp_path, [paths["h"]],
                          f'    printf("%.17g %.17g %d\\n", {gain}, x_trim[NX - 1], '
                          '(int)(sizeof u_trim / sizeof u_trim[0]));')
    assert float(out[0]) == table.gains[0].value
    assert float(out[1]) == op.x[-1]
    assert int(out[2]) == len(op.u)


def test_prefixed_headers_of_two_designs_share_a_translation_unit(designs, tmp_path):
    headers = []
    for kind in ("pid", "lqr"):
        _, _, ctrl, params = designs[kind]
        headers.append(export_all(ctrl, tmp_path, name=kind, study_params=params,
                                  prefix=f"{kind}_")["h"])
    out = compile_and_run(tmp_path, headers, '    printf("%d %d %.9g\\n", LQR_K_COLS, PID_NX, '
                                             "(double)pid_kp_theta);")
    assert out[:2] == ["9", "8"]
    assert float(out[2]) == pytest.approx(designs["pid"][2].gains["kp_theta"], rel=1e-7)
    with pytest.raises(ExportError, match="prefix must be empty or a C identifier"):
        to_header(designs["pid"][2], study_params={}, prefix="1x")


def test_header_names_are_sanitised_and_collisions_rejected(tmp_path):
    odd = GainTable(kind="custom", rate_hz=100.0, operating_point={},
                    gains=(Gain("k p-θ", 1.5, "1", "a"), Gain("2x", 2.5, "1", "b"),
                           Gain("int", 3.5, "1", "c"), Gain("M[a b,c]", 4.5, "1", "d")),
                    extra={"limit": math.inf, "bad */ comment": "x /* y */*/",
                           "rows": [[1, 2], [3]], "count": 7, "none": None, "empty": []})
    header = write_header(odd, tmp_path / "odd.h", study_params={"note": "*/ closes"})
    out = compile_and_run(tmp_path, [header], '    printf("%g %g %g %g %g %d %d\\n", '
                          "(double)k_p__, (double)g_2x, (double)int_, (double)M[0][0], "
                          "(double)limit, count, M_ROWS);")
    assert out == ["1.5", "2.5", "3.5", "4.5", "inf", "7", "1"]
    clash = GainTable(kind="custom", rate_hz=1.0, operating_point={},
                      gains=(Gain("k-p", 1.0, "1", "a"), Gain("k_p", 2.0, "1", "b")))
    with pytest.raises(ExportError, match="both named k_p"):
        to_header(clash, study_params={})


def test_mpc_exports_weights_horizon_bounds_and_qp_matrices(tmp_path):
    mpc_module = pytest.importorskip("recoilctl.design.mpc.mpc_design")
    from recoilctl.ocp.plants import planar3dof
    from recoilctl.ocp.recoil.launcher import preset
    from recoilctl.ocp.recoil.mount import recoil_input

    model = planar3dof.build()
    op = operating_point(model)
    ctrl = mpc_module.mpc(model, op, rate_hz=250.0, horizon=10, shots=[0.1],
                          pulse=preset("thesis-32acp").pulse(),
                          recoil_input=recoil_input(model, offset=0.05))
    table = ctrl.gain_table()
    kick = preset("thesis-32acp").pulse()
    params = {"plant": "planar3dof", "params": {},
              "launcher": {"preset": "thesis-32acp", "shape": kick.shape,
                           "impulse": kick.impulse, "duration": kick.duration,
                           "offset": 0.05}}
    paths = export_all(ctrl, tmp_path, name="mpc", study_params=params)
    for fmt, reader in READERS.items():
        assert reader(paths[fmt]).table == table, fmt
    doc = json.loads(paths["json"].read_text())
    assert doc["extra"]["horizon"] == 10
    np.testing.assert_array_equal(np.array(doc["extra"]["Ad"]), table.extra["Ad"])
    ad = np.array(table.extra["Ad"])
    out = compile_and_run(tmp_path, [paths["h"]],
                          '    printf("%d %d %d %.17g\\n", horizon, AD_ROWS, K_FALLBACK_COLS, '
                          "(double)Ad[0][3]);")
    assert [int(v) for v in out[:3]] == [10, ad.shape[0], model.nx]
    np.testing.assert_allclose(float(out[3]), ad[0, 3], rtol=1e-7)
    assert gain_matrices(table)["K_fallback"].rows == ("F1", "F2")
    with pytest.raises(ExportError, match="analytic launcher pulse"):
        rebuild(read_toml(paths["toml"]).table, model)
    rng = np.random.default_rng(3)
    for fmt, reader in READERS.items():
        exported = reader(paths[fmt])
        rebuilt = rebuild(exported.table, model, study_params=exported.study_params)
        assert rebuilt.gain_table() == table, fmt
        for t in (0.0, 0.06, 0.096, 0.1, 0.2):
            x = op.x + 0.02 * rng.standard_normal(model.nx)
            z = ctrl.initial_internal()
            np.testing.assert_array_equal(rebuilt.step(t, x, z)[0], ctrl.step(t, x, z)[0])


plain_keys = st.text(max_size=6)
scalars = (st.none() | st.booleans() | st.integers(-2 ** 62, 2 ** 62)
           | st.floats(allow_nan=False) | st.text(max_size=8))
plain_data = st.recursive(scalars, lambda inner: st.lists(inner, max_size=4)
                          | st.dictionaries(plain_keys, inner, max_size=4), max_leaves=12)
SMALL = GainTable(kind="pid", rate_hz=250.0, gains=(Gain("kp_theta", 0.1, "N*m/rad", "e"),),
                  operating_point={"model": "m", "x": {}, "u": {}, "residual": 0.0})


@pytest.mark.parametrize("write, read", [(to_json, from_json), (to_csv, from_csv),
                                         (to_toml, from_toml)])
@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(params=st.dictionaries(plain_keys, plain_data, max_size=5), extra=plain_data,
       text=st.tuples(*[st.text(max_size=8)] * 3))
@example(params={}, extra={"0\n": False}, text=("a\rb", "", "#, \"q\"\n"))
def test_any_plain_data_round_trips(write, read, params, extra, text):
    table = dataclasses.replace(SMALL, extra={"value": extra},
                                gains=SMALL.gains + (Gain(*text[:1], 1e-300, *text[1:]),))
    back = read(write(table, study_params=params))
    assert back.study_params == params
    assert back.table == table


def test_failing_serialiser_writes_nothing(designs, tmp_path, monkeypatch):
    _, _, ctrl, params = designs["pid"]
    old = export_all(ctrl, tmp_path / "old", name="pid", study_params=params)
    before = {p: p.read_bytes() for p in old.values()}

    def broken(*args, **kwargs):
        raise RuntimeError("serialiser failed")

    monkeypatch.setattr(export.gain_files, "to_toml", broken)  # export_all renders through it
    with pytest.raises(RuntimeError, match="serialiser failed"):
        export_all(ctrl, tmp_path / "old", name="pid", study_params=params)
    assert {p: p.read_bytes() for p in (tmp_path / "old").iterdir()} == before
    with pytest.raises(RuntimeError):
        export_all(ctrl, tmp_path / "new", name="pid", study_params=params)
    assert not list((tmp_path / "new").glob("*"))


def test_failure_mid_write_keeps_the_old_file(designs, tmp_path, monkeypatch):
    _, _, ctrl, params = designs["lqr"]
    target = write_json(designs["pid"][2], tmp_path / "gains.json", study_params=params)
    before = target.read_bytes()

    def crash(fd):
        raise OSError("disk full")

    monkeypatch.setattr(os, "fsync", crash)
    with pytest.raises(OSError, match="disk full"):
        write_json(ctrl, target, study_params=params)
    assert target.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["gains.json"]
    with pytest.raises(OSError):
        write_json(ctrl, tmp_path / "fresh.json", study_params=params)
    assert [p.name for p in tmp_path.iterdir()] == ["gains.json"]


def test_readers_reject_other_files(tmp_path):
    other = tmp_path / "other.json"
    other.write_text('{"design": "pid"}')
    with pytest.raises(ExportError, match="not a recoilctl-gains file"):
        read_json(other)
    bad = tmp_path / "bad.csv"
    bad.write_text("# format = \"recoilctl-gains\"\nname,value\nkp,1\n")
    with pytest.raises(ExportError, match="column row"):
        read_csv(bad)
    with pytest.raises(ExportError, match="not plain data"):
        to_json(SMALL, study_params={"pulse": object()})
