r"""Pseudo-Bayesian posture design: the information averaged over draws of the true geometry.

A design linearised at the nominal URDF (``theta = 0``) sees the information the nominal model
would give. The full geometric model is nonlinear in ``theta``, and the nominal point can be
special: on the UR5 with the marker (its nominal position the origin of ``tool0``, on the last
joint's axis), 25 combinations are identified at ``theta = 0`` but 27 at any true arm whose
marker is off that point, even by 0.2 mm. The fit estimates the 27 (it identifies its columns at
the data's own solution), so the held-out error it reaches is that of 27 combinations, which the
nominal design and its prediction never see (docs/method.md, "Predicted accuracy and posture
design").

**Prior.** The true geometry is ``theta ~ N(0, diag(s^2))``, per parameter ``s = scale_kind *
(length`` for a parameter in metres, ``angle`` for one in radians``)``, ``scale_kind`` from
:data:`PRIOR_KIND_SCALES` (origin translations and rotations 1, joint offsets 2, the marker 4, the
base 10; the perturbation ``adaptkin simulate`` draws its true arm from,
:func:`adaptkin.arms.geometric_setup.perturbation`). A gravity compliance
(``<joint>.compliance``) is drawn at its nominal value (standard deviation 0): the model is
linear in it, its column (the offset column times the joint's torque) moves only with the
deflected configuration, and its true value is a stiffness, not a machining error of the
prior's size (``simulate`` takes it as given, ``--true-compliance``).

**Criterion** (Chaloner & Verdinelli 1995, "Bayesian experimental design: a review",
*Statistical Science* 10(3), sec. 2.2, pseudo-Bayesian D-optimality): maximise the prior
expectation of the log det of the information, estimated over ``K`` seeded draws
``theta_1 .. theta_K``,

.. math::  \phi(D) = \frac{1}{K} \sum_{d=1}^{K} \log\det M_d(D), \qquad
    M_d(D) = \sum_{k \in D} B_{k,d}^T B_{k,d},

``B_{k,d}`` the whitened Jacobian of candidate ``k`` at ``theta_d`` on the combinations
identified there (:func:`adaptkin.calibration.information.structural_columns` over the
candidates, per draw). The optimiser is the D-optimal design's own (greedy start and Fedorov's
exchange, :func:`adaptkin.calibration.posture_design.d_optimal_design` given the list of the
draws' blocks): each swap's gain is the mean over draws of the log of its determinant ratio;
one draw at ``theta = 0`` is the plain criterion.

**Prediction under the prior** (:func:`prior_prediction`): the predicted held-out error of a
design at each draw, ``e_d`` (:func:`adaptkin.calibration.information.predict_accuracy` of
:class:`~adaptkin.calibration.information.GeometricJacobian` at ``theta_d``), combined as
``sqrt(mean_d e_d^2)``: the expected RMS held-out error over true arms from the prior.

Draws are seeded with ``seed + PRIOR_SEED`` so that they are not the true arms of a simulation
seeded ``0, 1, ...``.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from adaptkin.calibration.information import (
    GeometricJacobian,
    MeasurementJacobian,
    information_blocks,
    predict_accuracy,
    structural_columns,
)
from adaptkin.exceptions import InvalidArgument
from adaptkin.model.geometric_model import GeometricModel

__all__ = [
    "PRIOR_KIND_SCALES",
    "PRIOR_SEED",
    "prior_blocks",
    "prior_draws",
    "prior_prediction",
    "prior_std",
]

#: Standard deviation of each kind's error, in units of ``length`` (metres) or ``angle``
#: (radians).
PRIOR_KIND_SCALES: Mapping[str, float] = {
    "translation": 1.0,
    "rotation": 1.0,
    "offset": 2.0,
    "marker": 4.0,
    "base": 10.0,
}

#: Offset of the draws' seed (distinct from the seeds of simulated true arms).
PRIOR_SEED = 7_000_003


def _geometry(model: MeasurementJacobian) -> GeometricModel:
    if not isinstance(model, GeometricJacobian):
        raise InvalidArgument(
            "model", "the translation model is linear: its information does not depend on the "
            "geometry, so draws of the prior change nothing (use the full geometric model: "
            "--model offsets|full, or --base/--marker)"
        )  # fmt: skip
    return model.geometry


def prior_std(geometry: GeometricModel, length: float, angle: float) -> np.ndarray:
    """Prior standard deviation per parameter (p,) [m, rad or rad/Nm] (module docstring; 0 for
    a compliance).

    Raises:
        InvalidArgument: ``length`` or ``angle`` not finite and >= 0.
    """
    for name, value in (("length", length), ("angle", angle)):
        if not (np.isfinite(value) and value >= 0):
            raise InvalidArgument(name, f"must be finite and >= 0, got {value}")
    unplanned = [p.name for p in geometry.parameters
                 if p.kind not in PRIOR_KIND_SCALES and p.kind != "compliance"]  # fmt: skip
    if unplanned:
        raise InvalidArgument(
            "geometry", f"no posture prior for {', '.join(unplanned)}; valid kinds: "
            f"{', '.join(PRIOR_KIND_SCALES)}, compliance (drawn at its nominal value)"
        )  # fmt: skip
    scales = [PRIOR_KIND_SCALES.get(p.kind, 0.0) for p in geometry.parameters]
    units = [length if p.unit == "m" else angle for p in geometry.parameters]
    return np.array(scales) * np.array(units)


def prior_draws(
    model: MeasurementJacobian, length: float, angle: float, count: int, seed: int = 0
) -> np.ndarray:
    """``count`` seeded draws (count, p) of the true geometry from the prior.

    Raises:
        InvalidArgument: Not the full geometric model; ``count < 1``; bad scales.
    """
    geometry = _geometry(model)
    if int(count) < 1:
        raise InvalidArgument("count", f"need at least one draw of the prior, got {count}")
    std = prior_std(geometry, length, angle)
    rng = np.random.default_rng(seed + PRIOR_SEED)
    return rng.standard_normal((int(count), geometry.size)) * std[None]


def _model_at(model: MeasurementJacobian, theta: np.ndarray) -> GeometricJacobian:
    geometry = _geometry(model)
    return GeometricJacobian(geometry, theta, orientation=model.orientation_rows > 0)


def prior_blocks(
    model: MeasurementJacobian,
    thetas: np.ndarray,
    Q_cand: np.ndarray,
    noise_std: float,
    orientation_noise: float | None = None,
) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Per draw, the candidates' whitened blocks and the identified columns there:
    ``(blocks [(C, m, r_d)], columns [(r_d,)])``, the input of
    :func:`adaptkin.calibration.posture_design.d_optimal_design`."""
    blocks, columns = [], []
    for theta in np.atleast_2d(thetas):
        at = _model_at(model, theta)
        A = at.jacobians(Q_cand)
        cols = structural_columns(A)
        blocks.append(information_blocks(A, cols, noise_std, orientation_noise,
                                         at.orientation_rows))  # fmt: skip
        columns.append(cols)
    return blocks, columns


def prior_prediction(
    model: MeasurementJacobian,
    thetas: np.ndarray,
    Q: np.ndarray,
    noise_std: float,
    Q_held: np.ndarray,
    orientation_noise: float | None = None,
) -> float:
    """``sqrt(mean_d e_d^2)`` [m]: the predicted held-out error of measuring at ``Q`` over the
    draws ``thetas``, each on the combinations identified there over ``Q`` and ``Q_held``
    (:func:`adaptkin.calibration.information.predict_accuracy`)."""
    squares = [
        predict_accuracy(_model_at(model, theta), Q, noise_std, Q_held, None,
                         orientation_noise).held_out_rms ** 2
        for theta in np.atleast_2d(thetas)
    ]  # fmt: skip
    return float(np.sqrt(np.mean(squares)))
