r"""The freedom of a batch estimate along the directions the data leave undetermined
(:mod:`adaptkin.calibration.batch`'s :class:`~adaptkin.calibration.batch.SubspaceFit`), used to
keep parameters shared with other branches of a tree at nominal where the data allow
(:mod:`adaptkin.model.branches`): ``phi = phi_0 + P dphi`` with ``P`` the linear map of
:func:`priority_map`; :func:`prefer` applies it to a fit (covariance ``P cov P^T``).
"""

from __future__ import annotations

from dataclasses import replace
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from adaptkin.calibration.batch import SubspaceFit

__all__ = ["prefer", "priority_map"]


def priority_map(basis: np.ndarray, keys: np.ndarray) -> np.ndarray:
    r"""The map ``P`` (p, p) that moves a change ``dphi`` in ``span(basis)`` along the undetermined
    directions ``N`` (``basis``'s orthogonal complement) to keep high-key parameters unchanged.

    Lexicographic least change: in decreasing ``keys`` (int (p,); e.g.
    :func:`adaptkin.model.branches.branch_keys`), the norm of the change of that class's
    parameters is minimised over what the previous classes left free, ``dphi + N c``, which
    predicts the same data as ``dphi``. With one class, ``P`` is the projection on
    ``span(basis)`` (the minimum-norm change, unchanged).
    """
    p, r = basis.shape
    if r == p:
        return np.eye(p)
    N = _null_space(basis.T)  # (p, p - r)
    C = np.zeros((N.shape[1], p))  # dphi' = (I + N C) dphi
    Z = np.eye(N.shape[1])  # the freedom left in c
    for key in sorted(set(int(k) for k in keys), reverse=True):
        if Z.shape[1] == 0:
            break
        S = np.flatnonzero(keys == key)
        M = N[S] @ Z
        current = (np.eye(p) + N @ C)[S]
        C = C - Z @ (np.linalg.pinv(M, rcond=1e-10) @ current)
        Z = Z @ _null_space(M)
    return (np.eye(p) + N @ C) @ (basis @ basis.T)


def _null_space(matrix: np.ndarray, rcond: float = 1e-10) -> np.ndarray:
    """Orthonormal basis of the null space of ``matrix`` (columns)."""
    if matrix.shape[0] == 0:
        return np.eye(matrix.shape[1])
    _, s, Vt = np.linalg.svd(matrix, full_matrices=True)
    rank = int(np.sum(s > rcond * s[0])) if s.size and s[0] > 0 else 0
    return Vt[rank:].T


def prefer(fit: SubspaceFit, phi0: np.ndarray, keys: np.ndarray) -> SubspaceFit:
    """``fit`` with its change moved by :func:`priority_map` (same predictions of the data;
    covariance ``P cov P^T``; basis, support, residuals unchanged)."""
    P = priority_map(fit.basis, keys)
    cov = P @ fit.cov @ P.T
    return replace(
        fit,
        phi=phi0 + P @ (fit.phi - phi0),
        cov=cov,
        std=np.sqrt(np.maximum(np.diag(cov), 0.0)),
    )
