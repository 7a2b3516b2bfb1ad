"""The shared condensed phases: condense's own result, found again by content, read-only."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from recoilctl.design.mpc import condensed as store
from recoilctl.design.mpc.qp import PreviewQP, condense, prediction


def qp_of(seed: int) -> PreviewQP:
    rng = np.random.default_rng(seed)
    n, nx, nu = 8, 3, 2
    return PreviewQP(
        a=np.eye(nx) + 0.1 * rng.standard_normal((nx, nx)), b=rng.standard_normal((nx, nu)),
        state_weights=np.stack([np.diag(rng.uniform(0.5, 2.0, nx)) for _ in range(n)]),
        effort=0.1 * np.eye(nu), rate=0.5 * np.eye(nu), row_sample=np.array([2, 5]),
        row_state=rng.standard_normal((2, nx)), row_input=rng.standard_normal((2, nu)),
        row_weight=np.array([1.0, 3.0]), u_lb=np.full(nu, -0.3), u_ub=np.full(nu, 0.2),
        g=np.zeros((0, nx)), g_lb=np.zeros(0), g_ub=np.zeros(0))


def test_a_phase_is_condensed_once_and_found_again_by_its_content():
    qp = qp_of(1)
    form = store.condensed(qp, prediction(qp))
    direct = condense(qp)
    np.testing.assert_array_equal(form.P.toarray(), direct.P.toarray())
    np.testing.assert_array_equal(form.q_w, direct.q_w)
    # An equal problem built anew is the same form; one entry changed is another.
    again = dataclasses.replace(qp, row_weight=qp.row_weight.copy())
    assert store.condensed(again, prediction(again)) is form
    other = dataclasses.replace(qp, row_weight=np.array([1.0, 3.0 + 1e-12]))
    assert store.condensed(other, prediction(other)) is not form
    with pytest.raises(ValueError, match="read-only"):
        form.q_x[0, 0] = 1.0
    with pytest.raises(ValueError, match="read-only"):
        form.P.data[0] = 1.0


def test_only_the_last_forms_are_kept(monkeypatch):
    monkeypatch.setattr(store, "KEPT", 2)
    first, second, third = (qp_of(s) for s in (11, 12, 13))
    kept = store.condensed(first, prediction(first))
    store.condensed(second, prediction(second))
    store.condensed(third, prediction(third))
    assert len(store._FORMS) == 2 and store.digest(first) not in store._FORMS
    assert store.condensed(first, prediction(first)) is not kept
