r"""Kernels of the history stack and the information sum.

Each works in place on the arrays of its owner: the Python classes of
:mod:`adaptkin.estimation.history_stack` (whose docstring gives the recording rule), or the
estimator's state (:class:`adaptkin._kernels.state.EstimatorArrays`, fields ``stack_*``, ``S``,
``b``, ``bound_*``) in the compiled estimator step (:mod:`adaptkin._kernels.estimator`).

Stack counters: ``si = [count, version]`` (``version`` is incremented whenever ``S`` or ``b``
changes; the implicit update caches its operator per version) and
``sf = [lambda_min, rho]``, with ``rho = v^T S v`` the Rayleigh quotient of the kept unit vector
``v`` (``rho = lambda_min`` up to rounding when ``v`` is the eigenvector; any unit ``v`` keeps
the pruning bounds valid).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .linalg import cholesky, cholesky_solve

#: Relative margin by which a swap must raise lambda_min to be made.
SWAP_MARGIN = 1e-12


@njit(cache=True)
def gram_products(
    Wn: np.ndarray, Xn: np.ndarray, rows: np.ndarray, G: np.ndarray, g: np.ndarray
) -> None:
    """``G = Wn^T Wn`` (p, p) and ``g = Wn^T Xn`` (p,) over the rows ``rows``.

    Each entry is summed over ``rows`` in their order from zero, as ``sum(Wn[r, a] * Wn[r, c]
    for r in rows)`` would sum it, so the result is that sum bit for bit and ``G`` exactly
    symmetric; the loops run over whole rows of ``G`` (rank-one updates, one per row of
    ``Wn``), which the compiler vectorises (the entry-by-entry sums are reductions it cannot).
    """
    p = Wn.shape[1]
    for a in range(p):
        g[a] = 0.0
        Ga = G[a]
        for c in range(p):
            Ga[c] = 0.0
    for r in rows:
        w_r, x_r = Wn[r], Xn[r]
        for a in range(p):
            g[a] += w_r[a] * x_r
        for a in range(p):
            w = w_r[a]
            Ga = G[a]
            for c in range(p):
                Ga[c] += w * w_r[c]


@njit(cache=True)
def _store(
    W: np.ndarray,
    X: np.ndarray,
    times: np.ndarray,
    gram: np.ndarray,
    moment: np.ndarray,
    slot: int,
    Wn: np.ndarray,
    Xn: np.ndarray,
    t: float,
    rows: np.ndarray,
) -> None:
    m, p = Wn.shape
    for r in range(m):
        X[slot, r] = Xn[r]
        for c in range(p):
            W[slot, r, c] = Wn[r, c]
    times[slot] = t
    gram_products(Wn, Xn, rows, gram[slot], moment[slot])


@njit(cache=True)
def _sums(gram: np.ndarray, moment: np.ndarray, count: int, S: np.ndarray, b: np.ndarray) -> None:
    p = S.shape[0]
    for a in range(p):
        b[a] = 0.0
        for c in range(p):
            S[a, c] = 0.0
    for j in range(count):
        for a in range(p):
            b[a] += moment[j, a]
            for c in range(p):
                S[a, c] += gram[j, a, c]


@njit(cache=True)
def _slot_products(
    W: np.ndarray, count: int, v: np.ndarray, wv2: np.ndarray, rows: np.ndarray
) -> None:
    """``wv2[j] = |W_j v|^2``."""
    p = W.shape[2]
    for j in range(W.shape[0]):
        total = 0.0
        if j < count:
            for r in rows:
                s = 0.0
                for c in range(p):
                    s += W[j, r, c] * v[c]
                total += s * s
        wv2[j] = total


@njit(cache=True)
def _rayleigh(S: np.ndarray, v: np.ndarray) -> float:
    p = S.shape[0]
    total = 0.0
    for a in range(p):
        s = 0.0
        for c in range(p):
            s += S[a, c] * v[c]
        total += v[a] * s
    return total


@njit(cache=True)
def stack_refresh(
    W: np.ndarray,
    gram: np.ndarray,
    moment: np.ndarray,
    S: np.ndarray,
    b: np.ndarray,
    v: np.ndarray,
    wv2: np.ndarray,
    sf: np.ndarray,
    si: np.ndarray,
    rows: np.ndarray,
) -> None:
    """Recompute ``S``, ``b`` from the stored points, and ``lambda_min`` with its eigenvector
    (full symmetric eigendecomposition; used while the stack fills and on restore)."""
    count = si[0]
    _sums(gram, moment, count, S, b)
    values, vectors = np.linalg.eigh(S)
    sf[0] = values[0]
    for a in range(S.shape[0]):
        v[a] = vectors[a, 0]
    sf[1] = _rayleigh(S, v)
    _slot_products(W, count, v, wv2, rows)
    si[1] += 1


@njit(cache=True)
def stack_restore(
    W: np.ndarray,
    X: np.ndarray,
    times: np.ndarray,
    gram: np.ndarray,
    moment: np.ndarray,
    S: np.ndarray,
    b: np.ndarray,
    v: np.ndarray,
    wv2: np.ndarray,
    sf: np.ndarray,
    si: np.ndarray,
    count: int,
    rows: np.ndarray,
) -> None:
    """Rebuild products, sums and ``lambda_min`` from the first ``count`` points of ``W``,
    ``X`` (with the same arithmetic as when they were stored)."""
    gram[:] = 0.0
    moment[:] = 0.0
    for slot in range(count):
        _store(W, X, times, gram, moment, slot, W[slot].copy(), X[slot].copy(), times[slot], rows)
    si[0] = count
    if count > 0:
        stack_refresh(W, gram, moment, S, b, v, wv2, sf, si, rows)
    else:
        S[:] = 0.0
        b[:] = 0.0
        sf[:] = 0.0


@njit(cache=True)
def _inverse_iteration(S: np.ndarray, lam: float, v: np.ndarray, L: np.ndarray) -> bool:
    """Two steps of inverse iteration for the eigenvector of ``S`` nearest below ``lam``,
    starting from ``v`` (updated in place, unit norm); False if no shift gave a factor."""
    p = S.shape[0]
    scale = 0.0
    for a in range(p):
        scale = max(scale, abs(S[a, a]))
    delta = max(1e-6 * abs(lam), 1e-13 * scale, 1e-300)
    for _attempt in range(4):
        sigma = lam - delta
        for a in range(p):
            S[a, a] -= sigma
        ok = cholesky(S, L)
        for a in range(p):
            S[a, a] += sigma
        if ok:
            for _it in range(2):
                cholesky_solve(L, v, v)
                norm = 0.0
                for a in range(p):
                    norm += v[a] * v[a]
                norm = math.sqrt(norm)
                if not (norm > 0.0 and math.isfinite(norm)):
                    return False
                for a in range(p):
                    v[a] /= norm
            return True
        delta *= 100.0
    return False


@njit(cache=True)
def stack_consider(
    W: np.ndarray,
    X: np.ndarray,
    times: np.ndarray,
    gram: np.ndarray,
    moment: np.ndarray,
    S: np.ndarray,
    b: np.ndarray,
    v: np.ndarray,
    wv2: np.ndarray,
    sf: np.ndarray,
    si: np.ndarray,
    Wn: np.ndarray,
    Xn: np.ndarray,
    t: float,
    min_excitation2: float,
    work: np.ndarray,
    rows: np.ndarray,
) -> bool:
    r"""Offer ``(Wn, Xn)`` to the stack; return whether it was stored.

    Singular-value maximisation with pruned scoring (:mod:`adaptkin.estimation.history_stack`):
    ``beta_j = rho + |Wn v|^2 - |W_j v|^2 >= lambda_min(S - W_j^T W_j + Wn^T Wn)``; slots in
    decreasing ``beta_j`` are tested by a Cholesky factorisation of ``S_j - best I`` and only a
    passing slot's smallest eigenvalue is computed. ``work`` is scratch of
    :func:`adaptkin._kernels.state.stack_work_size` floats. Only the rows ``rows`` of the
    points enter the products (the others must be zero, as the orientation rows of a pose task
    are).
    """
    capacity, m, p = W.shape
    flat2 = 0.0
    for r in rows:
        for c in range(p):
            flat2 += Wn[r, c] * Wn[r, c]
    if flat2 < min_excitation2:  # ||Wn||_F < min_excitation
        return False
    count = si[0]
    if count < capacity:
        _store(W, X, times, gram, moment, count, Wn, Xn, t, rows)
        si[0] = count + 1
        stack_refresh(W, gram, moment, S, b, v, wv2, sf, si, rows)
        return True
    lam, rho = sf[0], sf[1]
    wv_new = 0.0
    for r in rows:
        s = 0.0
        for c in range(p):
            s += Wn[r, c] * v[c]
        wv_new += s * s
    bounds = work[:capacity]
    for j in range(capacity):
        bounds[j] = wv_new - wv2[j]  # beta_j - rho
    threshold = lam * (1.0 + SWAP_MARGIN)
    order = np.argsort(-bounds)
    if rho + bounds[order[0]] <= threshold:
        return False
    base = work[capacity : capacity + p * p].reshape(p, p)
    shifted = work[capacity + p * p : capacity + 2 * p * p].reshape(p, p)
    L = work[capacity + 2 * p * p : capacity + 3 * p * p].reshape(p, p)
    gram_products(Wn, Xn, rows, base, np.empty(p))
    for a in range(p):
        for c in range(p):
            base[a, c] += S[a, c]
    best, best_score = -1, threshold
    for k in range(capacity):
        slot = order[k]
        if rho + bounds[slot] <= best_score:
            break  # no later slot can beat best_score
        for a in range(p):
            for c in range(p):
                shifted[a, c] = base[a, c] - gram[slot, a, c]
            shifted[a, a] -= best_score
        if not cholesky(shifted, L):
            continue  # lambda_min(S_j) <= best_score
        for a in range(p):
            shifted[a, a] += best_score  # now S_j itself
        score = np.linalg.eigvalsh(shifted)[0]
        if score > best_score:
            best, best_score = slot, score
    if best < 0:
        return False
    _store(W, X, times, gram, moment, best, Wn, Xn, t, rows)
    _sums(gram, moment, count, S, b)
    sf[0] = best_score  # lambda_min(S_best), the new S up to summation order
    if not _inverse_iteration(S, best_score, v, L):
        values, vectors = np.linalg.eigh(S)
        sf[0] = values[0]
        for a in range(p):
            v[a] = vectors[a, 0]
    sf[1] = _rayleigh(S, v)
    _slot_products(W, count, v, wv2, rows)
    si[1] += 1
    return True


@njit(cache=True)
def sum_consider(
    S: np.ndarray,
    b: np.ndarray,
    si: np.ndarray,
    Wn: np.ndarray,
    Xn: np.ndarray,
    min_excitation2: float,
    rows: np.ndarray,
) -> bool:
    """Add ``Wn^T Wn`` to ``S`` and ``Wn^T Xn`` to ``b`` unless ``||Wn||_F < min_excitation``
    (:class:`adaptkin.estimation.history_stack.InformationSum`); ``si = [count, version]``. Only
    the rows
    ``rows`` enter (the others must be zero)."""
    p = Wn.shape[1]
    flat2 = 0.0
    for r in rows:
        for c in range(p):
            flat2 += Wn[r, c] * Wn[r, c]
    if flat2 < min_excitation2:
        return False
    G, g = np.empty((p, p)), np.empty(p)
    gram_products(Wn, Xn, rows, G, g)  # G exactly symmetric, so S stays so
    for a in range(p):
        b[a] += g[a]
        Sa, Ga = S[a], G[a]
        for c in range(p):
            Sa[c] += Ga[c]
    si[0] += 1
    si[1] += 1
    return True
