"""Batch least squares: outlier rejection, and too few samples left to determine a direction."""

from __future__ import annotations

import numpy as np
import pytest

from adaptkin.calibration.batch import robust_lstsq, subspace_fit
from adaptkin.exceptions import NotIdentifiable


def test_outliers_do_not_ruin_the_batch_fit():
    rng = np.random.default_rng(0)
    A = rng.normal(size=(600, 4))
    z_true = rng.normal(size=4)
    y = A @ z_true + rng.normal(0, 1e-4, 600)
    y[rng.choice(600, 6, replace=False)] += 0.03
    naive = np.linalg.lstsq(A, y, rcond=None)[0]
    fit = robust_lstsq(A, y, group=3)
    assert np.abs(fit.z - z_true).max() < 3e-5 < np.abs(naive - z_true).max()
    assert (~fit.keep).sum() >= 2 and fit.sigma < 2e-4


def test_too_few_samples_left_is_not_identifiable_rather_than_a_linear_algebra_error():
    # 20 consistent samples see only directions a and b; the only two that see c contradict
    # each other by metres: the robust fit rejects both, leaving c undetermined
    rng = np.random.default_rng(0)
    rows = np.hstack([rng.normal(size=(20, 2)), np.zeros((20, 1))])
    A = np.vstack([rows, [[0.0, 0.0, 1.0], [0.0, 0.0, 1.0]]])
    y = np.concatenate([rows @ [0.1, -0.2, 0.0], [1e3, -1e3]])
    with pytest.raises(NotIdentifiable, match="samples are left") as caught:
        subspace_fit(A, y, np.zeros(3), 1, 1e-3, 5.0, names=["a", "b", "c"])
    assert "a, b, c" in str(caught.value)


def test_the_blocked_normal_equations_agree_with_the_decomposition(monkeypatch):
    import adaptkin.calibration.batch as batch

    rng = np.random.default_rng(4)
    G, group, p = 3000, 3, 8
    A = rng.normal(size=(G * group, p))
    A[:, 7] = A[:, 6]  # one direction the data cannot see
    truth = rng.normal(size=p) * 1e-3
    y = A @ truth + rng.normal(0.0, 1e-4, size=G * group)
    y[30:36] += 0.05  # two glitched observations
    exact = batch.subspace_fit(A, y, np.zeros(p), group, 1e-3, 5.0)
    monkeypatch.setattr(batch, "LARGE_ROWS", 100)
    monkeypatch.setattr(batch, "BLOCK_ROWS", 1000)
    blocked = batch.subspace_fit(A, y, np.zeros(p), group, 1e-3, 5.0)
    assert blocked.rank == exact.rank == 7
    np.testing.assert_allclose(blocked.phi, exact.phi, rtol=0, atol=1e-12)
    np.testing.assert_allclose(blocked.support, exact.support, rtol=0, atol=1e-12)
    np.testing.assert_allclose(blocked.std, exact.std, rtol=1e-9)
    np.testing.assert_allclose(blocked.singular_values[:7], exact.singular_values[:7], rtol=1e-9)
    # below sqrt(eps) s_1 the squared form only gives round-off: both say "zero"
    assert (
        max(blocked.singular_values[7], exact.singular_values[7]) < 1e-6 * exact.singular_values[0]
    )
    assert np.array_equal(blocked.keep, exact.keep) and (~exact.keep).sum() == 2
    assert abs(blocked.sigma - exact.sigma) < 1e-12
