r"""How good a full-model estimate is: against the true arm (simulation) on held-out
configurations.

* :func:`held_out_rms`: RMS over configurations of ``|x(q; theta_a) - x(q; theta_b)|`` [m], the
  measured point of two models (estimate and truth) in the measurement frame;
* :func:`orientation_errors`: ``|log3(R_a R_b^T)|`` [rad] pair by pair, the angle of the
  rotation from one orientation to the other (the same as ``|log3(R_a^T R_b)|``);
* :func:`prediction_errors`: the largest difference of the two models' predictions of every
  measured quantity: the point [m] and the orientation ``|log3(R_a R_b^T)|`` [rad]. For a
  nonlinear model this is what "every identifiable combination converges" means: the
  parameters themselves are defined only up to the model's invariances (a finite move along
  them leaves the predictions unchanged but is not in the Jacobian's null space), while the
  predictions are not.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from adaptkin.calibration.geometric_fit import predict
from adaptkin.model.geometric_model import GeometricModel

__all__ = ["held_out_rms", "orientation_errors", "prediction_errors"]


def held_out_rms(
    geometry: GeometricModel,
    theta_a: np.ndarray,
    theta_b: np.ndarray,
    q: np.ndarray,
    truth: GeometricModel | None = None,
) -> float:
    """RMS distance [m] of the measured point of two models over configurations ``q``
    (K, nq): ``geometry`` at ``theta_a`` and ``truth`` (default ``geometry``; a model with the
    same parameter vector, e.g. the true arm's compliant one) at ``theta_b``."""
    xa, _, _ = predict(geometry, np.asarray(theta_a, dtype=float), q)
    xb, _, _ = predict(truth or geometry, np.asarray(theta_b, dtype=float), q)
    return float(np.sqrt(np.mean(np.sum((xa - xb) ** 2, axis=1))))


def orientation_errors(R_a: np.ndarray, R_b: np.ndarray) -> np.ndarray:
    """``|log3(R_a[k] R_b[k]^T)|`` (K,) [rad] of two stacks of rotations (K, 3, 3)."""
    return np.array(
        [np.linalg.norm(pin.log3(a @ b.T)) for a, b in zip(R_a, R_b, strict=True)], dtype=float
    )


def prediction_errors(
    geometry: GeometricModel, theta_a: np.ndarray, theta_b: np.ndarray, q: np.ndarray
) -> tuple[float, float]:
    """``(largest point error [m], largest orientation error [rad])`` between two models over
    configurations ``q`` (K, nq)."""
    xa, Ra, _ = predict(geometry, np.asarray(theta_a, dtype=float), q)
    xb, Rb, _ = predict(geometry, np.asarray(theta_b, dtype=float), q)
    return float(np.max(np.abs(xa - xb))), float(orientation_errors(Ra, Rb).max())
