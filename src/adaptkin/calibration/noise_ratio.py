r"""The noise ratio of a 6-D pose log: how much an orientation row weighs against a position row.

A pose log's fit (:mod:`adaptkin.calibration.geometric_fit`) stacks position rows ``x_k -
x(q_k)`` [m] and orientation rows ``w_R log3(R_k R(q_k)^T)`` [rad times m/rad]. Least squares
is the maximum-likelihood estimate when both kinds of row have the same noise, that is when
``w_R = sigma_p / sigma_R``: ``sigma_p`` [m] the standard deviation of one position component,
``sigma_R`` [rad] that of one orientation component. The library's default states ``w_R = 0.1
m/rad`` (1 mrad weighs as much as 0.1 mm: a motion-capture body). A camera on the flange
measuring a board, or a tracker with another orientation accuracy, has another ratio, and a
wrong one lets the fit trade the rows it underweights for the others: on the UR10 hand-eye
session of ``docs/real-data.md`` the full model's held-out position error is 4.65 mm at the
default 0.1 m/rad and 4.15 mm at the data's own ratio (0.5).

:func:`residual_ratio` reads the ratio off a fit's residuals, with each group's degrees of
freedom (variance component estimation, Förstner 1979; the REML estimate of a linear model):

.. math::  \hat\sigma_p^2 = \frac{r_p^T r_p}{n_p - h_p}, \qquad
           \hat\sigma_R^2 = \frac{r_R^T r_R}{n_R - h_R}, \qquad
           h_g = \operatorname{tr}(H_{gg}),\;
           H = J_F (J_F^T J_F)^{-1} J_F^T,

``r_p`` the position residuals [m], ``r_R`` the orientation residuals [rad] (unweighted),
``n_g`` the rows of a group and ``h_g`` their share of the fitted columns' leverage (``h_p +
h_R`` = the number of fitted columns ``F``), on the observations the robust rule kept.
:func:`estimate_orientation_weight` iterates: fit at ``w``, set ``w = sigma_p / sigma_R``,
until it changes by less than ``tolerance`` (relative); a fixed point is the ratio at which the
fit's own residuals have equal variance per row. The fits are plain (no priors): priors shrink
the fit, and with it the residuals the ratio is read from.

The residuals carry whatever the model misses as well as the sensor's noise, so the ratio is
the data's, not the sensor's datasheet; with few postures it is itself uncertain (23 postures,
69 position and 69 orientation rows for 30 columns, leave about 40 degrees of freedom per
group).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from adaptkin.calibration.geometric_fit import FitSettings, GeometryFit, fit_geometry
from adaptkin.calibration.geometric_lm import residuals
from adaptkin.exceptions import InvalidArgument
from adaptkin.model.geometric_model import GeometricModel

__all__ = [
    "ROUND_OFF",
    "WEIGHT_MISMATCH",
    "NoiseRatio",
    "estimate_orientation_weight",
    "residual_ratio",
    "stated_weight",
]

#: Residual noise below this [m or rad] per component is round-off: no ratio is read off it.
ROUND_OFF = 1e-9
#: A stated orientation weight more than this factor off the residuals' ratio is warned of.
WEIGHT_MISMATCH = 3.0


@dataclass(frozen=True)
class NoiseRatio:
    """The noise of a pose fit's two kinds of row.

    Attributes:
        weight: ``sigma_position / sigma_orientation`` [m/rad]: the orientation weight at which
            both kinds of row have the same variance.
        sigma_position: Standard deviation of one position component [m].
        sigma_orientation: Standard deviation of one orientation component [rad].
        iterations: Fits :func:`estimate_orientation_weight` took (0: read off one fit).
    """

    weight: float
    sigma_position: float
    sigma_orientation: float
    iterations: int = 0

    def to_dict(self) -> dict[str, float]:
        return {
            "orientation_weight_m_per_rad": self.weight,
            "sigma_position_m": self.sigma_position,
            "sigma_orientation_rad": self.sigma_orientation,
            "iterations": self.iterations,
        }

    def line(self, weight: float, estimated: bool) -> str:
        """The console line of a fit with orientation weight ``weight`` [m/rad]."""
        return (
            f"orientation rows weighted {weight:.3g} m/rad ("
            + ("estimated" if estimated else "stated")
            + f"); the fit's residuals: positions {self.sigma_position * 1e3:.3g} mm, "
            f"orientations {self.sigma_orientation * 1e3:.3g} mrad per component, a ratio of "
            f"{self.weight:.3g} m/rad"
        )

    def weight_warning(self, weight: float) -> str | None:
        """The warning for a stated ``weight`` [m/rad] more than ``WEIGHT_MISMATCH`` times off
        this ratio; None when it is within."""
        if max(self.weight / weight, weight / self.weight) <= WEIGHT_MISMATCH:
            return None
        return (
            f"orientation rows weighted {weight:.3g} m/rad, but the fit's residuals have "
            f"{self.weight:.3g} m/rad (positions {self.sigma_position * 1e3:.3g} mm, "
            f"orientations {self.sigma_orientation * 1e3:.3g} mrad per component): one kind "
            f"of row is underweighted; state --orientation-weight {self.weight:.2g}, or auto"
        )


def residual_ratio(
    geometry: GeometricModel,
    fit: GeometryFit,
    q: np.ndarray,
    x: np.ndarray,
    R: np.ndarray,
    weight: float,
) -> NoiseRatio:
    """The noise of each kind of row in ``fit`` (fitted with orientation weight ``weight``
    [m/rad]) on its kept observations (module docstring).

    Raises:
        InvalidArgument: ``weight`` not > 0, or a kind of row fitted to round-off (below
            ``ROUND_OFF``: noise-free data have no ratio to read).
    """
    if not weight > 0:
        raise InvalidArgument(
            "weight", f"must be > 0 [m/rad] to read orientation rows, got {weight}"
        )
    r, J = residuals(geometry, fit.theta, q, x, R, weight)
    keep = fit.keep
    r, J = r[keep], J[keep]
    K = r.shape[0]
    Jf = J[:, :, fit.fitted].reshape(K * 6, -1)
    leverage = np.zeros(K * 6)
    if Jf.shape[1]:
        norms = np.linalg.norm(Jf, axis=0)
        u, s, _ = np.linalg.svd(Jf / np.where(norms > 0, norms, 1.0), full_matrices=False)
        u = u[:, s > s[0] * 1e-10] if s.size and s[0] > 0 else u[:, :0]
        leverage = np.sum(u**2, axis=1)
    leverage = leverage.reshape(K, 6)
    dof_p = max(3 * K - float(leverage[:, :3].sum()), 1.0)
    dof_R = max(3 * K - float(leverage[:, 3:].sum()), 1.0)
    sigma_p = float(np.sqrt(np.sum(r[:, :3] ** 2) / dof_p))
    sigma_R = float(np.sqrt(np.sum((r[:, 3:] / weight) ** 2) / dof_R))
    if min(sigma_p, sigma_R) < ROUND_OFF:
        raise InvalidArgument(
            "orientation_weight", "the fit leaves only round-off residuals (positions "
            f"{sigma_p:.3g} m, orientations {sigma_R:.3g} rad per component): noise-free data "
            "have no noise ratio to read; state the weight instead"
        )  # fmt: skip
    return NoiseRatio(sigma_p / sigma_R, sigma_p, sigma_R)


def estimate_orientation_weight(
    geometry: GeometricModel,
    q: np.ndarray,
    x: np.ndarray,
    R: np.ndarray | None,
    settings: FitSettings | None = None,
    tolerance: float = 0.01,
    max_iterations: int = 20,
) -> NoiseRatio:
    """The orientation weight [m/rad] at which a plain fit of ``geometry`` on the pose
    observations ``(q, x, R)`` leaves both kinds of row the same variance (module docstring),
    starting from ``settings.orientation_weight``.

    Raises:
        InvalidArgument: No orientations (``R`` None), or a fit that leaves one kind of row
            only round-off (below ``ROUND_OFF``: noise-free data); the weight not settling
            within ``max_iterations`` fits (the ratio it reached is named).
    """
    if R is None:
        raise InvalidArgument(
            "orientation_weight", "'auto' needs orientation rows (rx, ry, rz in the log)"
        )
    s = replace(settings or FitSettings(), priors=None)
    weight = s.orientation_weight if s.orientation_weight > 0 else 0.1
    for iteration in range(1, max_iterations + 1):
        fit = fit_geometry(geometry, q, x, R, replace(s, orientation_weight=weight),
                           statistics=False)  # fmt: skip
        ratio = residual_ratio(geometry, fit, q, x, R, weight)
        if abs(ratio.weight - weight) <= tolerance * weight:
            return replace(ratio, iterations=iteration)
        weight = ratio.weight
    raise InvalidArgument(
        "orientation_weight", f"the noise ratio did not settle in {max_iterations} fits (last "
        f"{weight:.3g} m/rad); state it (e.g. --orientation-weight {weight:.2g})"
    )  # fmt: skip


def stated_weight(
    settings: FitSettings, orientation_weight: float | str | None
) -> tuple[FitSettings, bool]:
    """``settings`` with the orientation rows' weight ``orientation_weight`` [m/rad] (None: the
    settings' own), and whether it is ``"auto"``: to be estimated on the log
    (:func:`estimate_orientation_weight`), the settings' weight meanwhile.

    Raises:
        InvalidArgument: ``orientation_weight`` neither a number > 0 nor ``"auto"``.
    """
    if orientation_weight is None or orientation_weight == "auto":
        return settings, orientation_weight == "auto"
    if isinstance(orientation_weight, str) or not float(orientation_weight) > 0:
        raise InvalidArgument("orientation_weight", "a noise ratio > 0 [m/rad] or 'auto', "
                              f"got {orientation_weight!r}")  # fmt: skip
    return replace(settings, orientation_weight=float(orientation_weight)), False
