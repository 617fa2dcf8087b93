"""History stack: singular-value maximisation never lowers lambda_min."""

from __future__ import annotations

import numpy as np

from adaptkin.history_stack import HistoryStack


def test_lambda_min_never_decreases_and_matches_the_stored_points():
    rng = np.random.default_rng(0)
    stack = HistoryStack(capacity=6, n_params=3, dim=2)
    history = []
    for k in range(300):
        W = rng.normal(0, 1, (2, 3)) * rng.uniform(0.01, 1)
        stack.consider(W, rng.normal(0, 1, 2), t=k)
        history.append(stack.lambda_min)
        S = sum(stack.W[i].T @ stack.W[i] for i in range(len(stack)))
        np.testing.assert_allclose(stack.S, S, atol=1e-12)
        assert abs(stack.lambda_min - np.linalg.eigvalsh(S)[0]) < 1e-12
    assert np.all(np.diff(history) >= -1e-15)
    assert stack.full and history[-1] > history[10]


def test_a_swap_keeps_the_best_slot():
    rng = np.random.default_rng(1)
    stack = HistoryStack(capacity=3, n_params=2, dim=2)
    for _ in range(3):
        stack.consider(rng.normal(0, 1, (2, 2)), np.zeros(2))
    W_new = rng.normal(0, 3, (2, 2))
    scores = []
    for j in range(3):
        S = stack.S - stack.W[j].T @ stack.W[j] + W_new.T @ W_new
        scores.append(np.linalg.eigvalsh(S)[0])
    before = stack.lambda_min
    stored = stack.consider(W_new, np.ones(2))
    assert stored == (max(scores) > before)
    if stored:
        assert np.isclose(stack.lambda_min, max(scores))
        np.testing.assert_array_equal(stack.W[int(np.argmax(scores))], W_new)


def test_windows_without_motion_are_not_recorded():
    stack = HistoryStack(capacity=3, n_params=2, dim=2, min_excitation=1e-3)
    assert not stack.consider(np.full((2, 2), 1e-5), np.zeros(2))
    assert len(stack) == 0
