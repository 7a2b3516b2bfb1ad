"""Generated C, compiled with the strict flags and run in closed loop on the nonlinear model:
every kind on planar3dof and quad3d against its Python controller, step by step."""

from __future__ import annotations

import subprocess

import numpy as np
import pytest

from recoilctl.study.build import build_controller, build_plant, build_scenario, export_params
from recoilctl.cli.command_line import main
from recoilctl.design import registry
from recoilctl.design.codegen import (STRICT_FLAGS, CodegenError, CompiledController,
                                      ShadowedController, generate_code, run_sanitized)
from recoilctl.design.codegen.c_harness import compiler
from recoilctl.design.mpc.mpc_c import generate, layout_of
from recoilctl.design.export import export_all
from recoilctl.design.kind import DesignKind
from recoilctl.design.laws.place_kind import damped_poles
from recoilctl.design.mpc.mpc_design import mpc
from recoilctl.design.laws.place import place
from recoilctl.ocp.plants.trim import operating_point
from recoilctl.study import load_study
from recoilctl.validate.evaluate import evaluate

SHORT = ("scenario.t_end=0.65",)
PLANAR_LQR_Q = ("controller.weights={Q={theta=3283.0,x=100.0,y=100.0,theta_dot=32.8,"
                "int_x=20.0},R={F1=0.25,F2=0.25}}")
CASES = {
    "pid-planar": ("planar3dof", ("controller.saturate=true", "controller.anti_windup=true",
                                  "controller.gains.ki_theta=0.8", "controller.gains.ki_x=0.1")),
    "lqr-planar": ("planar3dof", ("controller.kind=lqr", "controller.saturate=true",
                                  'controller.integral=["x"]', PLANAR_LQR_Q)),
    "place-planar": ("planar3dof", ("controller.kind=place", "controller.poles=[-50,-50,-12,"
                                    "-12,[-4,3],[-4,-3],-2,-2.5]")),
    # the aim-hold MPC: it saturates the rotors through the shot, so the active-set code runs
    "mpc-planar": ("planar3dof", ("controller.kind=mpc", "controller.horizon=20",
                                  'controller.hold="aim"')),
    # the station-keeping MPC (the default tuning): the rank layout
    "mpc-station-planar": ("planar3dof", ("controller.kind=mpc",)),
    "mpc-station-quad3d": ("quad3d", ("controller.kind=mpc", "controller.horizon=12")),
    "pd-quad3d": ("quad3d", ("controller.kind=pd", "controller.saturate=true",
                             "controller.gains={kp=30, kd=8, kp_z=4, kd_z=4}")),
    "lqr-quad3d": ("quad3d", ("controller.kind=lqr",)),
    "place-quad3d": ("quad3d", ("controller.kind=lqr",)),  # placed at the LQR's, damped
    "mpc-quad3d": ("quad3d", ("controller.kind=mpc", "controller.horizon=12",
                              'controller.hold="aim"')),
}


METRIC_CASES = ("pid-planar", "lqr-planar", "pd-quad3d", "mpc-planar", "mpc-quad3d")
"""Cases whose metrics are also compared with a loop the Python controller drives."""


@pytest.fixture(scope="module")
def quad_study_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("studies") / "quad3d.toml"
    path.write_text('[plant]\nmodel = "quad3d"\n[launcher]\npreset = "thesis-32acp"\n')
    return str(path)


def _design(case, quad_file, extra=()):
    plant, sets = CASES[case]
    study = load_study(quad_file if plant == "quad3d" else None, sets + SHORT + tuple(extra))
    model = build_plant(study)
    op = operating_point(model)
    if case == "place-quad3d":  # the Bryson LQR's closed loop, damped: a placement that works
        poles = damped_poles(build_controller(study, model, op), study.controller.rate_hz)
        return study, model, op, place(model, op, poles=poles, rate_hz=study.controller.rate_hz)
    return study, model, op, build_controller(study, model, op)


def _closed_loop(study, model, op, ctrl, tmp_path, precision="float64", code=None):
    if code is None:
        code = generate_code(ctrl, model, name=ctrl.kind, study_params=export_params(study),
                             precision=precision)
    compiled = CompiledController(code, ctrl, directory=tmp_path / precision,
                                  shots=study.scenario.shots)
    shadow = ShadowedController(compiled, u_min=model.u_min, u_max=model.u_max)
    scenario = build_scenario(study, model, op)
    ev = evaluate(model, shadow, scenario, trim_u=op.u)
    return code, shadow, ev, scenario


@pytest.mark.parametrize("case", sorted(CASES))
def test_generated_code_matches_the_python_controller_in_closed_loop(case, quad_study_file,
                                                                     tmp_path):
    study, model, op, ctrl = _design(case, quad_study_file)
    code, shadow, ev, scenario = _closed_loop(study, model, op, ctrl, tmp_path)
    t, u_c, u_py = shadow.differences()
    assert len(t) >= round(scenario.t_end * ctrl.rate_hz)  # every sample of the run
    span = np.asarray(model.u_max) - np.asarray(model.u_min)
    np.testing.assert_allclose(u_c, u_py, rtol=1e-9, atol=1e-12 * span.max())
    if case.startswith("mpc"):
        assert code.meta["layout"] == ("rank" if "station" in case else "dense")
        counters, py = shadow.stats(), ctrl.stats()
        assert counters["qp_solves"] == py["active_set_solves"] > 0
        assert counters["fallbacks"] == py["fallbacks"] == 0
        assert 1 <= counters["iterations_max"] <= code.max_iterations
    if case not in METRIC_CASES:
        return
    # the same metrics as the Python controller driving the loop itself; not the time spent
    # saturated, which the simulator counts from commands beyond the limits, and the module
    # clips its commands itself
    reference = evaluate(model, ctrl, scenario, trim_u=op.u).metrics().worst.as_dict()
    for key, value in ev.metrics().worst.as_dict().items():
        if key == "saturation_time_s":
            continue
        if isinstance(value, float):
            np.testing.assert_allclose(value, reference[key], rtol=1e-6, atol=1e-9, err_msg=key)
        else:
            assert value == reference[key], key


@pytest.mark.parametrize("case", ["pid-planar", "mpc-planar"])
def test_float32_code_tracks_the_float64_controller(case, quad_study_file, tmp_path):
    study, model, op, ctrl = _design(case, quad_study_file)
    _, shadow, _, _ = _closed_loop(study, model, op, ctrl, tmp_path, precision="float32")
    _, u_c, u_py = shadow.differences()
    span = np.asarray(model.u_max) - np.asarray(model.u_min)
    np.testing.assert_allclose(u_c, u_py, rtol=1e-4, atol=1e-6 * span.max())
    assert np.max(np.abs(u_c - u_py)) > 0  # single precision really is in use


@pytest.mark.parametrize("case, layout", [("mpc-planar", "rank"),
                                          ("mpc-station-quad3d", "dense")])
def test_the_layout_not_picked_matches_the_python_controller_too(case, layout, quad_study_file,
                                                                 tmp_path):
    study, model, op, ctrl = _design(case, quad_study_file)
    assert layout_of(ctrl.solver_data()) != layout
    code = generate(ctrl, model, name="mpc", prefix="mpc", study_params=export_params(study),
                    layout=layout)
    assert code.meta["layout"] == layout
    _, shadow, _, _ = _closed_loop(study, model, op, ctrl, tmp_path, code=code)
    _, u_c, u_py = shadow.differences()
    span = np.asarray(model.u_max) - np.asarray(model.u_min)
    np.testing.assert_allclose(u_c, u_py, rtol=1e-9, atol=1e-12 * span.max())
    counters, py = shadow.stats(), ctrl.stats()
    assert counters["qp_solves"] == py["active_set_solves"] > 0 and counters["fallbacks"] == 0


def test_mpc_with_trigger_jitter_and_a_burst(tmp_path):
    study = load_study(None, ("controller.kind=mpc", "controller.horizon=20",
                              'controller.hold="aim"',
                              "scenario.trigger_jitter=0.005", "scenario.t_end=1.6",
                              "scenario.burst={start=0.5, count=3, interval=0.4}",
                              "scenario.shots=[]"))
    model = build_plant(study)
    op = operating_point(model)
    ctrl = build_controller(study, model, op)
    code, shadow, ev, _ = _closed_loop(study, model, op, ctrl, tmp_path)
    assert code.meta["previews"] and len(study.scenario.shots) == 3
    _, u_c, u_py = shadow.differences()
    np.testing.assert_allclose(u_c, u_py, rtol=1e-9, atol=1e-12 * float(model.u_max.max()))
    assert shadow.stats()["qp_solves"] > 0 and shadow.stats()["fallbacks"] == 0


def test_iteration_cap_is_honoured_and_the_fallback_taken_and_counted(tmp_path):
    study = load_study(None, ("controller.kind=mpc", "controller.horizon=20",
                              'controller.hold="aim"', *SHORT))
    model = build_plant(study)
    op = operating_point(model)
    ctrl = build_controller(study, model, op)
    scenario = build_scenario(study, model, op)
    states = []

    class Recording(CompiledController):
        def step(self, t, x, z):
            states.append((t, np.array(x), np.array(z)))
            return super().step(t, x, z)
    params = export_params(study)
    full = Recording(generate_code(ctrl, model, name="mpc", study_params=params), ctrl,
                     directory=tmp_path / "full", shots=study.scenario.shots)
    evaluate(model, full, scenario, trim_u=op.u)
    assert full.counters()["fallbacks"] == 0 and full.counters()["iterations_max"] >= 2
    capped_code = generate(ctrl, model, name="capped", prefix="capped", study_params=params,
                           max_iterations=1, primal_iterations=0)
    assert capped_code.max_iterations == 2 and "MAX_ITERATIONS 1" in capped_code.header
    capped = CompiledController(capped_code, ctrl, directory=tmp_path / "capped",
                                shots=study.scenario.shots)
    data = ctrl.solver_data()
    fell = 0
    for t, x, z in states:
        before = capped.counters()["fallbacks"]
        u, _ = capped.step(t, x, z)
        after = capped.counters()
        assert after["iterations"] <= 2  # one warm and one cold iteration at most
        if after["fallbacks"] > before:
            fell += 1
            expected = np.clip(data.u_trim - data.fallback @ (x - data.x_trim), data.u_lb,
                               data.u_ub)
            np.testing.assert_allclose(u, np.clip(expected, model.u_min, model.u_max),
                                       rtol=1e-12, atol=1e-12)
    counters = capped.counters()
    assert fell == counters["fallbacks"] > 0 and counters["iterations_max"] <= 2
    assert counters["qp_solves"] >= counters["fallbacks"]


def test_the_primal_method_takes_over_from_a_capped_primal_dual_one(tmp_path):
    """One primal-dual iteration a start converges at few steps; the primal active-set method
    then finds the minimiser DAQP finds in Python, with no fallback."""
    study = load_study(None, ("controller.kind=mpc", "controller.horizon=20",
                              'controller.hold="aim"', *SHORT))
    model = build_plant(study)
    op = operating_point(model)
    ctrl = build_controller(study, model, op)
    code = generate(ctrl, model, name="primal", prefix="primal",
                    study_params=export_params(study), max_iterations=1)
    nv = code.meta["inputs"]  # 4 nv primal iterations, as the Python box QP's
    assert f"PRIMAL_ITERATIONS {4 * nv}" in code.header and code.max_iterations == 2 + 4 * nv
    _, shadow, _, _ = _closed_loop(study, model, op, ctrl, tmp_path, code=code)
    _, u_c, u_py = shadow.differences()
    np.testing.assert_allclose(u_c, u_py, rtol=1e-9, atol=1e-12 * float(model.u_max.max()))
    counters = shadow.stats()
    assert counters["fallbacks"] == 0 and counters["iterations_max"] > 2


def test_sanitizers_find_nothing_in_the_mpc(quad_study_file, tmp_path):
    for case in ("mpc-quad3d", "mpc-station-quad3d"):  # the dense and the rank layout
        study, model, op, ctrl = _design(case, quad_study_file)
        code, shadow, _, _ = _closed_loop(study, model, op, ctrl, tmp_path / case)
        t, u_c, _ = shadow.differences()
        xs = np.array(shadow.measured)
        trel = np.array([shadow.compiled.trigger_time(tt) for tt in t])
        u = run_sanitized(code, xs, trel, tmp_path / case / "asan")
        # the same commands as the library built with -O2 gave in the loop
        np.testing.assert_allclose(u, u_c, rtol=1e-12, atol=1e-12 * float(np.max(model.u_max)))
        if case.startswith("mpc"):
            assert shadow.stats()["qp_solves"] > 0  # the active-set code ran


def test_the_module_and_its_gain_header_compile_together(tmp_path):
    study = load_study(None, ("controller.kind=lqr",))
    model = build_plant(study)
    op = operating_point(model)
    ctrl = build_controller(study, model, op)
    params = export_params(study)
    export_all(ctrl, tmp_path / "gains", name="lqr", study_params=params, prefix="lqr_")
    code = generate_code(ctrl, model, name="lqr", study_params=params)
    files = code.write(tmp_path / "code")
    assert "lqr_step(lqr_state *s, const lqr_real x[LQR_NX]" in code.header
    assert "t_since_trigger_or_negative" in code.header and "theta [rad]" in code.header
    assert "malloc" not in code.source and "sin(" not in code.source
    unit = tmp_path / "both.c"
    unit.write_text(f'#include "{tmp_path / "gains" / "lqr.h"}"\n#include "{files["h"]}"\n'
                    f'#include "{files["c"]}"\n')
    done = subprocess.run([compiler(), *STRICT_FLAGS, "-c", "-o", str(tmp_path / "both.o"),
                           str(unit)], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr


def test_pd_module_uses_no_libm(quad_study_file, tmp_path):
    study, model, op, ctrl = _design("pd-quad3d", quad_study_file)
    code = generate_code(ctrl, model, name="pd", study_params=export_params(study))
    assert "#include <math.h>" not in code.source
    compiled = CompiledController(code, ctrl, directory=tmp_path)
    # large attitudes and rates: the series sine and cosine against libm's through CasADi
    rng = np.random.default_rng(3)
    for _ in range(50):
        x = op.x + rng.uniform(-1.4, 1.4, model.nx)
        u_c, _ = compiled.step(0.0, x, np.zeros(0))
        u_py, _ = ctrl.step(0.0, x, np.zeros(0))
        np.testing.assert_allclose(u_c, np.clip(u_py, model.u_min, model.u_max), rtol=1e-12,
                                   atol=1e-9)


def test_generators_refuse_what_they_cannot_write():
    study = load_study(None, ("controller.kind=mpc", "controller.horizon=20"))
    model = build_plant(study)
    op = operating_point(model)
    pulse, b = study.launcher.pulse, build_scenario(study, model, op).recoil_input
    close = mpc(model, op, rate_hz=250.0, horizon=20, shots=(0.5, 0.55), pulse=pulse,
                recoil_input=b)
    with pytest.raises(CodegenError, match="share the MPC's horizon"):
        generate_code(close, model, name="mpc", study_params={})
    bounded = mpc(model, op, rate_hz=250.0, horizon=20, shots=(0.5,), pulse=pulse,
                  recoil_input=b, attitude_bound=0.3)
    with pytest.raises(CodegenError, match="state constraints"):
        generate_code(bounded, model, name="mpc", study_params={})
    with pytest.raises(CodegenError, match="prefix"):
        generate_code(build_controller(load_study(), model, op), model, name="pid",
                      prefix="1bad", study_params={})
    plain = registry.kind("lqr")
    other = DesignKind(name="test-nocode", summary="a kind without a generator",
                       build=plain.build)
    registry.register(other)
    try:
        ctrl = build_controller(load_study(None, ("controller.kind=lqr",)), model, op)
        ctrl._kind = "test-nocode"
        with pytest.raises(CodegenError, match="no C generator"):
            generate_code(ctrl, model, name="x", study_params={})
    finally:
        registry.unregister("test-nocode")


def test_cli_codegen_writes_the_module(tmp_path, capsys):
    status = main(["codegen", "--method", "lqr", "--out", str(tmp_path), "--float32"])
    out, err = capsys.readouterr()
    assert (status, err) == (0, "")
    assert (tmp_path / "lqr.h").is_file() and (tmp_path / "lqr.c").is_file()
    assert "typedef float lqr_real;" in (tmp_path / "lqr.h").read_text()
    assert "lqr.h" in out
    status = main(["codegen", "--method", "lqr", "--float32", "--float64"])
    _, err = capsys.readouterr()
    assert status == 2 and err.startswith("recoilctl: usage error:")
    status = main(["codegen", "--method", "pd", "--out", str(tmp_path)])
    _, err = capsys.readouterr()
    assert status == 2 and len(err.strip().splitlines()) == 1
