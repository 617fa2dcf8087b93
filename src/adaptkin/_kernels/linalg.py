r"""Small dense linear algebra for the kernels (sizes 1..~40), without allocation.

Everything works on caller-provided scratch arrays (no allocation here; the history stack's
swap scoring and the gate's median, elsewhere, do allocate):

* :func:`lu_factor` / :func:`lu_apply` / :func:`lu_solve` / :func:`lu_inverse`: ``A x = b`` by
  Gaussian elimination with partial pivoting (as LAPACK ``dgetrf``/``dgetrs``, unblocked), the
  factors kept for more right-hand sides;
* :func:`cholesky` / :func:`cholesky_solve`: ``A = L L^T`` for symmetric ``A``; the
  factorisation fails (returns False) exactly when a pivot is not positive, i.e. when ``A`` is
  not numerically positive definite (the stack's slot test);
* :func:`smallest_singular_value`: one-sided (Hestenes) Jacobi, singular values to high relative
  accuracy;
* :func:`log3`: the rotation vector of a rotation matrix, as ``pinocchio.log3``;
  :func:`rotation_error`: ``log3(A B^T)``, the orientation error of the controllers.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True)
def lu_factor(A: np.ndarray, LU: np.ndarray, pivots: np.ndarray) -> bool:
    """``P A = L U`` with partial pivoting, ``L`` (unit diagonal) and ``U`` stored in ``LU``
    (n x n), row swaps in ``pivots`` (n,); False if a pivot is exactly zero."""
    n = A.shape[0]
    for r in range(n):
        for c in range(n):
            LU[r, c] = A[r, c]
    for k in range(n):
        pivot, big = k, abs(LU[k, k])
        for r in range(k + 1, n):
            if abs(LU[r, k]) > big:
                pivot, big = r, abs(LU[r, k])
        pivots[k] = pivot
        if big == 0.0:
            return False
        if pivot != k:
            for c in range(n):
                LU[k, c], LU[pivot, c] = LU[pivot, c], LU[k, c]
        inverse = 1.0 / LU[k, k]
        for r in range(k + 1, n):
            LU[r, k] *= inverse
            factor = LU[r, k]
            if factor != 0.0:
                for c in range(k + 1, n):
                    LU[r, c] -= factor * LU[k, c]
    return True


@njit(cache=True)
def lu_apply(LU: np.ndarray, pivots: np.ndarray, b: np.ndarray, out: np.ndarray) -> None:
    """``out = A^-1 b`` from :func:`lu_factor` (``out`` may alias ``b``)."""
    n = LU.shape[0]
    if out is not b:
        for r in range(n):
            out[r] = b[r]
    for k in range(n):
        p = pivots[k]
        if p != k:
            out[k], out[p] = out[p], out[k]
    for r in range(n):
        s = out[r]
        for c in range(r):
            s -= LU[r, c] * out[c]
        out[r] = s
    for r in range(n - 1, -1, -1):
        s = out[r]
        for c in range(r + 1, n):
            s -= LU[r, c] * out[c]
        out[r] = s / LU[r, r]


@njit(cache=True)
def inverse_frobenius2(LU: np.ndarray, pivots: np.ndarray, column: np.ndarray) -> float:
    r"""``||A^-1||_F^2`` from :func:`lu_factor` (``column`` (n,) scratch).

    Since ``||A^-1||_2 <= ||A^-1||_F``, ``sigma_min(A) >= 1 / ||A^-1||_F``: a certified lower
    bound on the smallest singular value for ``n`` solves.
    """
    n = LU.shape[0]
    total = 0.0
    for j in range(n):
        for r in range(n):
            column[r] = 0.0
        column[j] = 1.0
        lu_apply(LU, pivots, column, column)
        for r in range(n):
            total += column[r] * column[r]
    return total


@njit(cache=True)
def lu_solve(
    A: np.ndarray, b: np.ndarray, LU: np.ndarray, pivots: np.ndarray, out: np.ndarray
) -> bool:
    """Solve ``A out = b`` (n x n): :func:`lu_factor` into ``LU``, ``pivots``, then
    :func:`lu_apply`. Returns False (``out`` undefined) if a pivot is exactly zero."""
    if not lu_factor(A, LU, pivots):
        return False
    lu_apply(LU, pivots, b, out)
    return True


@njit(cache=True)
def lu_inverse(
    A: np.ndarray, LU: np.ndarray, pivots: np.ndarray, column: np.ndarray, out: np.ndarray
) -> bool:
    """``out = A^-1`` (n x n): one :func:`lu_factor`, then :func:`lu_apply` per column
    (``column`` (n,) scratch). False if a pivot is exactly zero."""
    n = A.shape[0]
    if not lu_factor(A, LU, pivots):
        return False
    for j in range(n):
        for r in range(n):
            column[r] = 0.0
        column[j] = 1.0
        lu_apply(LU, pivots, column, column)
        for r in range(n):
            out[r, j] = column[r]
    return True


@njit(cache=True)
def cholesky(A: np.ndarray, L: np.ndarray) -> bool:
    """Lower factor ``L`` of ``A = L L^T`` (reads the lower triangle of ``A``); False if ``A`` is
    not numerically positive definite (a pivot ``<= 0`` or NaN)."""
    n = A.shape[0]
    for j in range(n):
        s = A[j, j]
        for k in range(j):
            s -= L[j, k] * L[j, k]
        if not s > 0.0:
            return False
        d = math.sqrt(s)
        L[j, j] = d
        for i in range(j + 1, n):
            s = A[i, j]
            for k in range(j):
                s -= L[i, k] * L[j, k]
            L[i, j] = s / d
    return True


@njit(cache=True)
def cholesky_solve(L: np.ndarray, b: np.ndarray, out: np.ndarray) -> None:
    """``out = (L L^T)^-1 b`` from a factor of :func:`cholesky` (``out`` may alias ``b``)."""
    n = L.shape[0]
    for i in range(n):
        s = b[i]
        for k in range(i):
            s -= L[i, k] * out[k]
        out[i] = s / L[i, i]
    for i in range(n - 1, -1, -1):
        s = out[i]
        for k in range(i + 1, n):
            s -= L[k, i] * out[k]
        out[i] = s / L[i, i]


@njit(cache=True)
def _all_finite_2d(A: np.ndarray) -> bool:
    for r in range(A.shape[0]):
        for c in range(A.shape[1]):
            if not math.isfinite(A[r, c]):
                return False
    return True


@njit(cache=True)
def smallest_singular_value(A: np.ndarray, work: np.ndarray) -> float:
    r"""Smallest singular value of the square ``A`` (n x n) by one-sided Jacobi.

    Columns of ``work`` (n, n), a copy of ``A``, are rotated pairwise until orthogonal to
    ``1e-15`` relative (at most 60 sweeps); the singular values are then their norms. NaN or
    inf in, NaN out.
    """
    n = A.shape[0]
    if not _all_finite_2d(A):
        return math.nan
    for r in range(n):
        for c in range(n):
            work[r, c] = A[r, c]
    for _sweep in range(60):
        rotated = False
        for p in range(n - 1):
            for q in range(p + 1, n):
                alpha = 0.0
                beta = 0.0
                gamma = 0.0
                for r in range(n):
                    alpha += work[r, p] * work[r, p]
                    beta += work[r, q] * work[r, q]
                    gamma += work[r, p] * work[r, q]
                if gamma == 0.0 or abs(gamma) <= 1e-15 * math.sqrt(alpha * beta):
                    continue
                rotated = True
                zeta = (beta - alpha) / (2.0 * gamma)
                t = math.copysign(1.0, zeta) / (abs(zeta) + math.sqrt(1.0 + zeta * zeta))
                cs = 1.0 / math.sqrt(1.0 + t * t)
                sn = cs * t
                for r in range(n):
                    wp, wq = work[r, p], work[r, q]
                    work[r, p] = cs * wp - sn * wq
                    work[r, q] = sn * wp + cs * wq
        if not rotated:
            break
    smallest = math.inf
    for c in range(n):
        norm2 = 0.0
        for r in range(n):
            norm2 += work[r, c] * work[r, c]
        if math.isnan(norm2):
            return math.nan
        smallest = min(smallest, math.sqrt(norm2))
    return smallest


@njit(cache=True)
def log3(M: np.ndarray, out: np.ndarray) -> None:
    r"""Rotation vector ``w`` with ``exp3(w) = M`` (|w| <= pi), as ``pinocchio.log3``.

    ``theta = atan2(|vee(M - M^T)| / 2, (tr M - 1) / 2)``; away from ``pi``,
    ``w = theta / (2 sin theta) vee(M - M^T)``; near ``pi`` the axis comes from the symmetric
    part, ``(M + M^T) / 2 - cos(theta) I = (1 - cos theta) a a^T``, signed by ``vee``.
    """
    v0 = M[2, 1] - M[1, 2]
    v1 = M[0, 2] - M[2, 0]
    v2 = M[1, 0] - M[0, 1]
    s = 0.5 * math.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
    c = 0.5 * (M[0, 0] + M[1, 1] + M[2, 2] - 1.0)
    theta = math.atan2(s, c)
    if c > -0.99:
        factor = 0.5 * (1.0 + theta * theta / 6.0) if s < 1e-8 else theta / (2.0 * s)
        out[0], out[1], out[2] = factor * v0, factor * v1, factor * v2
        return
    one_minus_c = 1.0 - c
    d0 = (M[0, 0] - c) / one_minus_c
    d1 = (M[1, 1] - c) / one_minus_c
    d2 = (M[2, 2] - c) / one_minus_c
    if d0 >= d1 and d0 >= d2:
        a0 = math.sqrt(max(d0, 0.0))
        a1 = 0.5 * (M[0, 1] + M[1, 0]) / (one_minus_c * a0)
        a2 = 0.5 * (M[0, 2] + M[2, 0]) / (one_minus_c * a0)
    elif d1 >= d2:
        a1 = math.sqrt(max(d1, 0.0))
        a0 = 0.5 * (M[0, 1] + M[1, 0]) / (one_minus_c * a1)
        a2 = 0.5 * (M[1, 2] + M[2, 1]) / (one_minus_c * a1)
    else:
        a2 = math.sqrt(max(d2, 0.0))
        a0 = 0.5 * (M[0, 2] + M[2, 0]) / (one_minus_c * a2)
        a1 = 0.5 * (M[1, 2] + M[2, 1]) / (one_minus_c * a2)
    norm = math.sqrt(a0 * a0 + a1 * a1 + a2 * a2)
    sign = -1.0 if a0 * v0 + a1 * v1 + a2 * v2 < 0.0 else 1.0
    scale = sign * theta / norm
    out[0], out[1], out[2] = scale * a0, scale * a1, scale * a2


@njit(cache=True)
def rotation_error(A: np.ndarray, B: np.ndarray, M: np.ndarray, out: np.ndarray) -> None:
    """``out = log3(A B^T)`` [rad], the rotation vector carrying ``B`` onto ``A`` in the frame
    both are expressed in (``M`` scratch (3, 3)); the tracking error (4) is
    ``rotation_error(R_d, R)``."""
    for a in range(3):
        for b in range(3):
            value = 0.0
            for k in range(3):
                value += A[a, k] * B[b, k]
            M[a, b] = value
    log3(M, out)
