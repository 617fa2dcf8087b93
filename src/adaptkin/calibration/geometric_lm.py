r"""The numerical steps of the full model's batch fit (:mod:`adaptkin.calibration.geometric_fit`):
the model's prediction and residuals, and the damped Gauss-Newton (Levenberg-Marquardt) step.

Residuals, stacked per observation ``k`` (``K`` observations, ``m`` rows each),

.. math::  r_k(\theta) = \big(x_k - x(q_k; \theta),\; w_R \log_3(R_k R(q_k; \theta)^T)\big),

[m] (``w_R`` [m/rad] the orientation rows' weight), and ``J = dr/d(-theta)``, the prediction's
``theta``-Jacobian ``Y`` (its orientation rows weighted too). :func:`levenberg_marquardt` moves
only the given columns: each step is the least-squares solution of the linearised system with the
priors' rows and a damping, accepted when the cost decreases (module docstring of
:mod:`~adaptkin.calibration.geometric_fit`, step 4); :func:`covariance` is the estimate's
covariance on the directions the data and priors determine.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from adaptkin._kernels.chain_passes import rotation_errors_batch
from adaptkin.model.geometric_model import GeometricModel

if TYPE_CHECKING:
    from adaptkin.calibration.geometric_fit import FitSettings

__all__ = ["covariance", "levenberg_marquardt", "min_norm_solve", "predict", "residuals"]


def predict(
    geometry: GeometricModel, theta: np.ndarray, q: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(x (K, 3), R (K, 3, 3), Y (K, 6, p))`` of the model at ``theta`` on configurations
    ``q`` (K, nq)."""
    return geometry.linearize(theta).evaluate_many(np.asarray(q, dtype=float))


def residuals(
    geometry: GeometricModel,
    theta: np.ndarray,
    q: np.ndarray,
    x: np.ndarray,
    R: np.ndarray | None,
    weight: float,
) -> tuple[np.ndarray, np.ndarray]:
    """``r`` (K, m) and ``J = dr/dtheta`` (K, m, p) with the sign of ``-Y``'s prediction."""
    x_model, R_model, Y = predict(geometry, theta, q)
    if R is None:
        return x - x_model, Y[:, :3]
    ori = np.empty((len(q), 3))
    rotation_errors_batch(np.ascontiguousarray(R, dtype=float), R_model, ori)  # log3(R R_model^T)
    r = np.concatenate([x - x_model, weight * ori], axis=1)
    Y[:, 3:] *= weight  # Y is this call's own array: its orientation rows weighted in place
    return r, Y


def min_norm_solve(H: np.ndarray, g: np.ndarray, rcond: float) -> np.ndarray:
    """The minimum-norm least-squares solution ``d`` of a stacked system ``A d = b`` from its
    normal equations ``H = A^T A``, ``g = A^T b``: ``d = sum_i v_i (v_i^T g) / lambda_i`` over
    the eigenpairs of ``H`` with ``lambda_i > rcond^2 lambda_max``, which is what
    ``numpy.linalg.lstsq(A, b, rcond)`` gives (singular values ``sqrt(lambda_i)`` below
    ``rcond`` times the largest dropped) up to rounding. ``H`` is formed once per step of
    :func:`levenberg_marquardt` from the ``(rows, n)`` Jacobian and reused by every damping it
    tries; the columns are scaled to unit norm and only identified ones enter, so ``H`` is
    well conditioned (the UR5's full model: condition number of the scaled columns ~60, of
    ``H`` ~3500), and the step is the QR solution's up to rounding amplified by that condition
    number (relative errors ~1e-12); the iteration's fixed point, ``J^T r = 0``, is the same."""
    values, vectors = np.linalg.eigh(H)
    top = values[-1] if values.size else 0.0
    kept = values > (rcond**2) * top
    return vectors[:, kept] @ ((vectors[:, kept].T @ g) / values[kept])


def covariance(J: np.ndarray, sigma: float, sigmas: np.ndarray, rcond: float) -> np.ndarray:
    """``sigma^2 (J^T J + sigma^2 P)^+`` on the directions the data (and priors) determine."""
    prior = np.where(np.isfinite(sigmas), 1.0 / sigmas**2, 0.0)
    H = J.T @ J + sigma**2 * np.diag(prior)
    values, vectors = np.linalg.eigh(H)
    top = values.max() if values.size else 0.0
    kept = values > (rcond**2) * top
    inverse = (vectors[:, kept] / values[kept]) @ vectors[:, kept].T
    return sigma**2 * inverse


def levenberg_marquardt(
    geometry: GeometricModel,
    theta: np.ndarray,
    data: tuple[np.ndarray, np.ndarray, np.ndarray | None, float],
    keep: np.ndarray,
    sigmas: np.ndarray,
    prior_mean: np.ndarray,
    s: FitSettings,
    columns: list[int],
) -> tuple[np.ndarray, np.ndarray, np.ndarray, int, bool]:
    """Step 4 of :mod:`adaptkin.calibration.geometric_fit` on the kept observations, moving
    only ``columns`` (the others stay where ``theta`` has them), at most ``s.max_iterations``
    steps; returns the new ``theta``, its residuals, Jacobian, the number of steps, and whether
    it converged (its last step below ``s.tolerance``, or no damping lowered the cost) rather
    than stopped at ``s.max_iterations``.

    Each step solves the linearised, augmented system in columns scaled to unit norm,
    ``[J D^-1; sqrt(noise P) D^-1; sqrt(lambda) I] (D d) = [r; -sqrt(noise P) (theta -
    theta_0); 0]`` (``D`` the column norms of ``J``), by least squares through its normal
    equations (:func:`min_norm_solve`): the ``rows x n`` data block enters once per step as
    ``(J D^-1)^T (J D^-1)`` and ``(J D^-1)^T r``, whatever the number of dampings tried.
    """
    cols = np.asarray(columns, dtype=int)
    n = cols.size
    prior_rows = np.where(np.isfinite(sigmas[cols]), 1.0 / sigmas[cols], 0.0)
    has_prior = prior_rows > 0
    r, J = residuals(geometry, theta, *data)

    def noise_of(residuals: np.ndarray) -> float:
        rows = residuals[keep].ravel()
        return max(float(rows @ rows) / max(rows.size - n, 1), 1e-30)

    def cost(residuals: np.ndarray, th: np.ndarray, noise: float) -> float:
        rows = residuals[keep].ravel()
        prior = prior_rows * (th[cols] - prior_mean[cols])
        return float(rows @ rows + noise * prior @ prior)

    damping, iterations, converged = 0.0, 0, False
    theta = theta.copy()
    while iterations < s.max_iterations:
        noise = noise_of(r) if has_prior.any() else 0.0
        current = cost(r, theta, noise)
        Jk = J[keep].reshape(-1, J.shape[2])[:, cols]
        norms = np.linalg.norm(Jk, axis=0)
        norms[norms == 0] = 1.0
        Js = Jk / norms
        # the data block's normal equations, once per step (the dampings below reuse them)
        H_data, g_data = Js.T @ Js, Js.T @ r[keep].ravel()
        accepted = False
        for _ in range(12):
            H, g = H_data.copy(), g_data.copy()
            if has_prior.any():
                P = np.sqrt(noise) * np.diag(prior_rows)[has_prior] / norms
                H += P.T @ P
                g += P.T @ (-(np.sqrt(noise) * prior_rows[has_prior])
                            * (theta[cols] - prior_mean[cols])[has_prior])  # fmt: skip
            if damping > 0:
                H[np.diag_indices(n)] += damping
            step = min_norm_solve(H, g, s.rcond) / norms
            candidate = theta.copy()
            candidate[cols] += step
            r_new, J_new = residuals(geometry, candidate, *data)
            if cost(r_new, candidate, noise) <= current:
                theta, r, J = candidate, r_new, J_new
                damping = damping / 10.0 if damping > 1e-12 else 0.0
                accepted = True
                break
            damping = max(damping * 10.0, 1e-8)
        iterations += 1
        if not accepted or np.max(np.abs(step)) < s.tolerance:
            converged = True
            break
    return theta, r, J, iterations, converged
