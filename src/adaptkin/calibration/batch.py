r"""Batch least squares: residual-based rejection of outliers, and the well-determined subspace.

Both solve a stacked linear model whose rows come in groups of ``group`` (the axes of one sample
or window), e.g. ``x_k - x_nominal(q_k) = Y(q_k) dphi`` [m] on absolute positions or
``X_i - W_i phi_0 = W_i dphi`` [m] on window differences:

* :func:`robust_lstsq`: least squares, then residual-based rejection: the scale is
  ``s = 1.4826 MAD(r)`` of all residual components (the standard deviation for Gaussian noise);
  every observation (group of rows) with a component beyond ``threshold * s`` is rejected and the
  rest refitted, until the rejected set no longer changes.
* :func:`subspace_fit`: the stacked regressor ``A`` (G * group, p) is decomposed,
  ``A = U diag(s) V^T``; directions with ``s_j > rcond s_1`` are *well determined*, ``V_r`` their
  basis. :func:`robust_lstsq` solves ``(A V_r) z = y`` and the estimate is
  ``phi = phi_0 + V_r z`` (the rest stays at nominal), with covariance
  ``sigma^2 V_r (V_r^T A^T A V_r)^-1 V_r^T`` [m^2] and ``sigma`` the residual standard deviation.
  The *support* of parameter ``k`` is ``||V_r[k, :]||``: 1 when it is determined on its own, 0
  when the data say nothing about it, in between when only a combination with others is
  determined.

A regressor of more than :data:`LARGE_ROWS` rows (a long log at a high rate) is not decomposed:
:func:`subspace_fit` then takes ``V_r`` and the singular values from the eigenvalues of
``A^T A`` and solves the robust fit on the normal equations, both accumulated over blocks of
:data:`BLOCK_ROWS` rows, so that its memory is that of ``A`` and a block. With
``rcond = 1e-3`` the squared condition number (1e6 at the cut) is far from round-off; the
estimate agrees with the decomposition's to about ``1e-10`` relative (singular values below
``sqrt(eps) s_1 ~ 1e-8 s_1`` are then round-off, not the decomposition's).

* :func:`priority_map`, :func:`prefer` (:mod:`adaptkin.calibration.batch_priority`,
  re-exported): the estimate's freedom along the undetermined directions, used to keep
  parameters shared with other branches of a tree at nominal where the data allow.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from adaptkin.calibration.batch_priority import prefer, priority_map
from adaptkin.exceptions import NotIdentifiable

__all__ = [
    "BLOCK_ROWS",
    "LARGE_ROWS",
    "MAD_TO_STD",
    "RobustFit",
    "StackedRows",
    "SubspaceFit",
    "fit_rows",
    "prefer",
    "priority_map",
    "robust_lstsq",
    "subspace_fit",
]

#: Rows of ``A`` above which :func:`subspace_fit` works on blocked normal equations.
LARGE_ROWS = 200_000
#: Rows per block of the normal equations.
BLOCK_ROWS = 1 << 17

#: ``1.4826 MAD`` estimates the standard deviation of Gaussian data.
MAD_TO_STD = 1.4826


@dataclass
class RobustFit:
    """Result of :func:`robust_lstsq`.

    Attributes:
        z: Solution in the coordinates of the columns given.
        keep: Mask (G,) of the observation groups kept.
        sigma: Residual standard deviation per row [units of y], ``sqrt(RSS / (rows - r))``.
        iterations: Refits done.
    """

    z: np.ndarray
    keep: np.ndarray
    sigma: float
    iterations: int


def robust_lstsq(
    A: np.ndarray,
    y: np.ndarray,
    group: int,
    threshold: float = 5.0,
    max_iterations: int = 10,
    floor: float = 1e-9,
) -> RobustFit:
    """Least squares ``A z = y`` with residual-based rejection of whole observations.

    Rows come in groups of ``group`` (the axes of one sample or window). After each fit, the
    scale ``s = 1.4826 MAD`` of the kept residual components is computed and every group with a
    component beyond ``threshold * s`` (of the current fit) is dropped; refit until the kept set is
    stable.

    Args:
        A: (G * group, r) full column rank.
        y: (G * group,).
        group: Rows per observation.
        threshold: Rejection threshold in robust standard deviations.
        max_iterations: Upper bound on refits.
        floor: Smallest scale [units of y], so noise-free data are not rejected for rounding.
    """
    G = A.shape[0] // group
    keep = np.ones(G, dtype=bool)
    z = np.zeros(A.shape[1])
    iterations = 0
    for iterations in range(1, max_iterations + 1):  # noqa: B007
        rows = np.repeat(keep, group)
        z = np.linalg.lstsq(A[rows], y[rows], rcond=None)[0]
        r = (y - A @ z).reshape(G, group)
        kept = r[keep].ravel()
        scale = max(MAD_TO_STD * float(np.median(np.abs(kept - np.median(kept)))), floor)
        new_keep = np.all(np.abs(r) <= threshold * scale, axis=1)
        if np.array_equal(new_keep, keep):
            break
        keep = new_keep
    rows = np.repeat(keep, group)
    dof = max(int(rows.sum()) - A.shape[1], 1)
    rss = float(np.sum((y[rows] - A[rows] @ z) ** 2))
    return RobustFit(z, keep, float(np.sqrt(rss / dof)), iterations)


@dataclass
class SubspaceFit:
    """A least-squares estimate restricted to the well-determined subspace.

    Attributes:
        phi: Estimate (p,) [m]; nominal along directions the data do not determine.
        cov: Covariance (p, p) [m^2].
        std: Standard deviations (p,) [m] (of the estimate; see ``support``).
        basis: ``V_r`` (p, r), orthonormal basis of the determined directions.
        singular_values: All singular values of the stacked regressor.
        support: ``||V_r[k, :]||`` per parameter (1: determined alone, 0: not at all).
        sigma: Residual standard deviation per row [m].
        keep: Mask of the observations kept by the robust rule.
    """

    phi: np.ndarray
    cov: np.ndarray
    std: np.ndarray
    basis: np.ndarray
    singular_values: np.ndarray
    support: np.ndarray
    sigma: float
    keep: np.ndarray

    @property
    def rank(self) -> int:
        """Number of determined directions ``r`` (columns of ``basis``)."""
        return int(self.basis.shape[1])


@dataclass(frozen=True)
class StackedRows:
    """The rows of ``A``, ``y`` made on demand, a block of observations at a time (a long log:
    no ``(rows, p)`` array is ever held).

    Attributes:
        observations: Number of observations G (groups of ``group`` rows).
        group: Rows per observation.
        columns: p.
        block: ``block(observations) -> (A_b (len * group, p), y_b (len * group,))`` for a
            slice or an integer array of observations.
    """

    observations: int
    group: int
    columns: int
    block: Callable[[slice | np.ndarray], tuple[np.ndarray, np.ndarray]]

    def slices(self) -> list[slice]:
        """Observation slices of about :data:`BLOCK_ROWS` rows."""
        size = max(1, BLOCK_ROWS // self.group)
        return [
            slice(k, min(k + size, self.observations)) for k in range(0, self.observations, size)
        ]

    @property
    def rows(self) -> int:
        """Rows of ``A``."""
        return self.observations * self.group


def fit_rows(
    source: StackedRows,
    phi0: np.ndarray,
    rcond: float,
    threshold: float,
    names: Sequence[str] = (),
    hint: str = "",
) -> SubspaceFit:
    """:func:`subspace_fit` on rows made block by block: the decomposition of the stacked arrays
    up to :data:`LARGE_ROWS` rows (the same result as :func:`subspace_fit` on them), the blocked
    normal equations above."""
    if source.rows <= LARGE_ROWS:
        parts = [source.block(b) for b in source.slices()]
        A = np.concatenate([a for a, _ in parts]) if parts else np.zeros((0, source.columns))
        y = np.concatenate([v for _, v in parts]) if parts else np.zeros(0)
        return subspace_fit(A, y, phi0, source.group, rcond, threshold, names=names, hint=hint)
    return _blocked_subspace_fit(source, phi0, rcond, threshold, None, names, hint)


def subspace_fit(
    A: np.ndarray,
    y: np.ndarray,
    phi0: np.ndarray,
    group: int,
    rcond: float,
    threshold: float,
    basis: np.ndarray | None = None,
    names: Sequence[str] = (),
    hint: str = "",
) -> SubspaceFit:
    """Robust least squares ``A dphi = y`` on the well-determined directions of ``A``.

    Args:
        A: Stacked regressor (G * group, p).
        y: Stacked data (G * group,), net of the nominal prediction.
        phi0: Nominal values (p,).
        group: Rows per observation (the task axes).
        rcond: Keep directions with ``s_j > rcond * s_1``.
        threshold: Robust rejection threshold (MADs).
        basis: Use these directions instead of the SVD's (p, r).
        names: Parameter names, for the error when nothing can be determined.
        hint: What to do about it (e.g. which joints to move).

    Raises:
        NotIdentifiable: No direction is determined, or too few samples are left after the
            robust rejection to determine the kept directions.
    """
    if A.shape[0] > LARGE_ROWS:

        def rows_of(b: slice | np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            if isinstance(b, slice):
                return A[b.start * group : b.stop * group], y[b.start * group : b.stop * group]
            index = (np.asarray(b)[:, None] * group + np.arange(group)).ravel()
            return A[index], y[index]

        source = StackedRows(A.shape[0] // group, group, A.shape[1], rows_of)
        return _blocked_subspace_fit(source, phi0, rcond, threshold, basis, names, hint)
    singular = np.linalg.svd(A, compute_uv=False)
    if basis is None:
        _, s, Vt = np.linalg.svd(A, full_matrices=False)
        r = int(np.sum(s > rcond * s[0])) if s.size and s[0] > 0 else 0
        basis = Vt[:r].T
    p = A.shape[1]
    if basis.shape[1] == 0:
        raise NotIdentifiable(
            "the data determine no combination of the selected parameters", names, hint
        )
    Ar = A @ basis
    fit = robust_lstsq(Ar, y, group, threshold)
    rows = np.repeat(fit.keep, group)
    information = Ar[rows].T @ Ar[rows]
    if np.linalg.matrix_rank(information) < basis.shape[1]:
        raise NotIdentifiable(
            f"only {int(fit.keep.sum())} samples are left after rejecting outliers, too few to "
            f"determine {basis.shape[1]} directions",
            names,
            "record a longer, richer motion",
        )
    cov_z = fit.sigma**2 * np.linalg.inv(information)
    cov = basis @ cov_z @ basis.T
    return SubspaceFit(
        phi=phi0 + basis @ fit.z,
        cov=cov,
        std=np.sqrt(np.maximum(np.diag(cov), 0.0)),
        basis=basis,
        singular_values=singular,
        support=np.linalg.norm(basis, axis=1) if p else np.zeros(0),
        sigma=fit.sigma,
        keep=fit.keep,
    )


def _blocked_subspace_fit(
    source: StackedRows,
    phi0: np.ndarray,
    rcond: float,
    threshold: float,
    basis: np.ndarray | None,
    names: Sequence[str],
    hint: str,
    max_iterations: int = 10,
    floor: float = 1e-9,
) -> SubspaceFit:
    """:func:`subspace_fit` on normal equations accumulated over blocks (module docstring)."""
    p, group, G = source.columns, source.group, source.observations
    slices = source.slices()
    gram = np.zeros((p, p))
    moment_all = np.zeros(p)
    for b in slices:
        A_b, y_b = source.block(b)
        gram += A_b.T @ A_b
        moment_all += A_b.T @ y_b
    values, vectors = np.linalg.eigh(gram)
    order = np.argsort(values)[::-1]
    singular = np.sqrt(np.maximum(values[order], 0.0))
    if basis is None:
        r = int(np.sum(singular > rcond * singular[0])) if singular.size and singular[0] > 0 else 0
        basis = vectors[:, order[:r]]
    if basis.shape[1] == 0:
        raise NotIdentifiable(
            "the data determine no combination of the selected parameters", names, hint
        )
    keep = np.ones(G, dtype=bool)
    residual = np.empty((G, group))
    z: np.ndarray = np.zeros(basis.shape[1])
    information = basis.T @ gram @ basis
    for _ in range(max_iterations):
        # the kept observations' normal equations: all of them minus the (few) rejected ones
        gram_kept, moment_kept = gram.copy(), moment_all.copy()
        rejected = np.flatnonzero(~keep)
        if rejected.size:
            A_r, y_r = source.block(rejected)
            gram_kept -= A_r.T @ A_r
            moment_kept -= A_r.T @ y_r
        information = basis.T @ gram_kept @ basis
        if np.linalg.matrix_rank(information) < basis.shape[1]:
            break
        z = np.linalg.solve(information, basis.T @ moment_kept)
        for b in slices:
            A_b, y_b = source.block(b)
            residual[b] = (y_b - (A_b @ basis) @ z).reshape(-1, group)
        kept = residual[keep].ravel()
        scale = max(MAD_TO_STD * float(np.median(np.abs(kept - np.median(kept)))), floor)
        new_keep = np.all(np.abs(residual) <= threshold * scale, axis=1)
        if np.array_equal(new_keep, keep):
            break
        keep = new_keep
    if np.linalg.matrix_rank(information) < basis.shape[1]:
        raise NotIdentifiable(
            f"only {int(keep.sum())} samples are left after rejecting outliers, too few to "
            f"determine {basis.shape[1]} directions",
            names,
            "record a longer, richer motion",
        )
    dof = max(int(keep.sum()) * group - basis.shape[1], 1)
    sigma = float(np.sqrt(np.sum(residual[keep] ** 2) / dof))
    cov = basis @ (sigma**2 * np.linalg.inv(information)) @ basis.T
    return SubspaceFit(
        phi=phi0 + basis @ z,
        cov=cov,
        std=np.sqrt(np.maximum(np.diag(cov), 0.0)),
        basis=basis,
        singular_values=singular,
        support=np.linalg.norm(basis, axis=1) if p else np.zeros(0),
        sigma=sigma,
        keep=keep,
    )
