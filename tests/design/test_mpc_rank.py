"""The MPC's phases as rank updates of the no-shot QP (:mod:`recoilctl.design.mpc.low_rank`),
against each phase's Hessian as :func:`recoilctl.design.mpc.qp.condense` forms it, solved by
LAPACK."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from recoilctl.study.build import build_plant
from recoilctl.design.mpc.mpc_design import mpc
from recoilctl.design.mpc.low_rank import RankUpdateError, rank_updates
from recoilctl.ocp.plants import quad3d
from recoilctl.ocp.recoil.mount import recoil_input
from recoilctl.design.mpc.qp import condense, prediction
from recoilctl.ocp.plants.trim import operating_point
from recoilctl.study import load_study

RATE_HZ = 250.0
SHOT_S = 0.5
"""A shot on a sample instant (125 samples at 250 Hz)."""


@pytest.fixture(scope="module", params=["planar3dof", "quad3d"])
def station(request):
    """The station-keeping MPC (the default ``mpc``) of the default study's planar plant at
    horizon 60, or of the quad3d at horizon 20."""
    study = load_study()
    model = build_plant(study) if request.param == "planar3dof" else quad3d.build()
    op = operating_point(model)
    b = recoil_input(model, offset=study.launcher.offset) if request.param == "planar3dof" \
        else recoil_input(model)
    horizon = 60 if request.param == "planar3dof" else 20
    ctrl = mpc(model, op, rate_hz=RATE_HZ, horizon=horizon, shots=(SHOT_S,),
               pulse=study.launcher.pulse, recoil_input=b)
    return request.param, horizon, ctrl


def test_every_phase_equals_its_directly_formed_qp(station):
    _, _, ctrl = station
    data = ctrl.solver_data()
    updates = data.rank_updates
    assert len(updates.terms[0]) == 0 and updates.rank > 0
    for p, ph in enumerate(data.phases):
        hess_inv, law, offset = updates.phase(p)
        n = len(ph.hess)
        cond = np.linalg.cond(ph.hess)
        # the inverse, the law and the offset solve the phase's own equations ...
        assert np.abs(ph.hess @ hess_inv - np.eye(n)).max() < 1e-14 * cond
        assert np.abs(ph.hess @ law + ph.q_s).max() < 1e-12 * np.abs(ph.q_s).max()
        assert np.abs(ph.hess @ offset + ph.q_c).max() <= 1e-14 * cond * max(
            np.abs(ph.q_c).max(), 1e-300)
        # ... and agree with LAPACK's solve of them, within its own conditioning
        direct = np.linalg.solve(ph.hess, -ph.q_s)
        assert np.abs(law - direct).max() < 1e-14 * cond * np.abs(direct).max()
        # the controller steps with these numbers
        assert np.array_equal(ph.law[0], law) and np.array_equal(ph.hess_inv, hess_inv)


def test_the_terms_are_the_aim_samples_and_exit_rows_shared_by_every_phase(station):
    plant, horizon, ctrl = station
    updates = ctrl.solver_data().rank_updates
    directions = 1 if plant == "planar3dof" else 2  # a roll about a forward barrel moves nothing
    exit_rows = 1 if plant == "planar3dof" else 3   # one pointing row per aim angle, no jitter
    # the aim window of +-0.01 s around a shot on a sample covers samples -2 .. 2
    assert updates.rank == 5 * directions + exit_rows
    # one aim term per sample 1 .. N and direction, one exit row per interval 0 .. N-1
    assert len(updates.rows) == horizon * (directions + exit_rows)
    assert sum(len(t) for t in updates.terms) > len(updates.rows)  # shared across phases
    # the bank's columns and Gram matrix are H0^-1 G' and G H0^-1 G'
    np.testing.assert_allclose(updates.columns, updates.rows @ updates.hess_inv, rtol=0,
                               atol=1e-12 * np.abs(updates.columns).max())
    np.testing.assert_allclose(updates.gram, updates.rows @ updates.columns.T, rtol=0,
                               atol=1e-12 * np.abs(updates.gram).max())


def test_a_phase_that_differs_by_more_than_its_shot_terms_is_refused(station):
    _, _, ctrl = station
    problems = [qp for qp, _, _ in ctrl._problems]
    maps = prediction(problems[0])
    forms = [condense(qp, maps) for qp in problems]
    forms[1] = condense(replace(problems[1], effort=2 * problems[1].effort), maps)
    zeros = [np.zeros(problems[0].horizon * problems[0].nu)] * len(problems)
    with pytest.raises(RankUpdateError, match="phase 1"):
        rank_updates(problems, forms, zeros, scale=1.0)
