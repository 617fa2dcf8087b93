r"""How good a full-model estimate is: against the true arm (simulation) on held-out
configurations, and on the combinations the data can identify.

* :func:`held_out_rms`: RMS over configurations of ``|x(q; theta_a) - x(q; theta_b)|`` [m], the
  measured point of two models (estimate and truth) in the measurement frame;
* :func:`identified_combination_error`: ``max |V_r^T (theta_a - theta_b)|`` with ``V_r`` the
  right singular vectors of the stacked ``theta``-Jacobian at ``theta_b`` whose singular values
  exceed ``rcond`` times the largest, columns scaled to unit norm: the error of what the data
  can determine, in [m] or [rad] (scaled columns mix them as the data do).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from adaptkin.calibration.geometric_fit import predict
from adaptkin.model.geometric_model import GeometricModel

__all__ = ["held_out_rms", "identified_combination_error"]


def held_out_rms(
    geometry: GeometricModel, theta_a: np.ndarray, theta_b: np.ndarray, q: np.ndarray
) -> float:
    """RMS distance [m] of the measured point of two models over configurations ``q``
    (K, nq)."""
    xa, _, _ = predict(geometry, np.asarray(theta_a, dtype=float), q)
    xb, _, _ = predict(geometry, np.asarray(theta_b, dtype=float), q)
    return float(np.sqrt(np.mean(np.sum((xa - xb) ** 2, axis=1))))


def identified_combination_error(
    geometry: GeometricModel,
    theta_a: np.ndarray,
    theta_b: np.ndarray,
    q: np.ndarray,
    rows: Sequence[int] = (0, 1, 2),
    rcond: float = 1e-6,
) -> tuple[float, int]:
    """``(max error of the identified combinations, their number)`` (module docstring)."""
    _, _, Y = predict(geometry, np.asarray(theta_b, dtype=float), q)
    J = Y[:, list(rows)].reshape(-1, geometry.size)
    norms = np.linalg.norm(J, axis=0)
    scale = np.where(norms > 0, norms, 1.0)
    _, s, Vt = np.linalg.svd(J / scale, full_matrices=False)
    r = int(np.sum(s > rcond * s[0]))
    V = Vt[:r].T / scale[:, None]  # combinations of the unscaled parameters
    delta = np.asarray(theta_a, dtype=float) - np.asarray(theta_b, dtype=float)
    return float(np.max(np.abs(V.T @ delta))) if r else 0.0, r
