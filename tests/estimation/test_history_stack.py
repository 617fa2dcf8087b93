"""History stack: singular-value maximisation never lowers lambda_min."""

from __future__ import annotations

import numpy as np

from adaptkin.estimation.history_stack import HistoryStack, InformationSum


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


def exhaustive_choice(stack: HistoryStack, W: np.ndarray) -> int | None:
    """Slot the unpruned rule swaps ``W`` into (None: no swap), scoring every slot."""
    scores = [
        np.linalg.eigvalsh(stack.S - stack.W[j].T @ stack.W[j] + W.T @ W)[0]
        for j in range(stack.capacity)
    ]
    best = int(np.argmax(scores))
    return best if scores[best] > stack.lambda_min * (1.0 + 1e-12) else None


def test_pruned_scoring_makes_the_same_choices_as_scoring_every_slot():
    rng = np.random.default_rng(3)
    for p, m in ((2, 2), (6, 3), (9, 6)):
        stack = HistoryStack(capacity=8, n_params=p, dim=m)
        swaps = 0
        for k in range(400):
            W = rng.normal(0, 1, (m, p)) * rng.uniform(0.01, 1)
            was_full = stack.full
            expected = exhaustive_choice(stack, W) if was_full else len(stack)
            stored = stack.consider(W, rng.normal(0, 1, m), t=k)
            assert stored == (expected is not None)
            if stored:
                np.testing.assert_array_equal(stack.W[expected], W)
                swaps += was_full
        assert swaps > 10  # the full-stack rule was exercised


def test_information_sum_keeps_every_excited_point_and_never_loses_information():
    rng = np.random.default_rng(4)
    info = InformationSum(n_params=3, dim=2, min_excitation=1e-3)
    S, b, history = np.zeros((3, 3)), np.zeros(3), []
    for _ in range(200):
        W, X = rng.normal(0, 1, (2, 3)) * rng.uniform(0, 1), rng.normal(0, 1, 2)
        if np.linalg.norm(W) < 1e-3:
            W = W * 0  # below the excitation floor: must be ignored
        version = info.version
        added = info.consider(W, X)
        assert added == (np.linalg.norm(W) >= 1e-3)
        assert info.version == version + added  # the update law's cache key moves with S
        if added:
            S, b = S + W.T @ W, b + W.T @ X
        history.append(info.lambda_min)
    np.testing.assert_allclose(info.S, S, atol=1e-12)
    np.testing.assert_allclose(info.b, b, atol=1e-12)
    assert abs(info.lambda_min - np.linalg.eigvalsh(S)[0]) < 1e-10
    assert np.all(np.diff(history) >= -1e-12) and not info.full
    twin = info.copy()
    twin.consider(np.ones((2, 3)), np.ones(2))
    assert not np.array_equal(twin.S, info.S)
