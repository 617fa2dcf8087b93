r"""Would gravity compliances help? A score test on a rigid fit's residuals.

A rigid calibration (no ``<joint>.compliance`` parameter) leaves residuals ``r`` (stacked, n
rows: positions [m], and a pose log's orientation rows weighted by ``w_R`` [m/rad]) at its
estimate ``theta``. Adding the compliances ``c`` of the revolute chain joints that carry mass
(``q_true = q + offset + c tau_g(q)``, :mod:`adaptkin.model.compliance`) changes the
prediction, at first order, by ``C dc``: ``C``'s column of joint ``j`` is that joint's offset
column times its gravity torque ``tau_j(q)`` [Nm] at each observation, the compliances'
Jacobian at ``c = 0``. With ``A`` the Jacobian of the geometry's identified columns and
``P = I - A A^+`` the projection onto what no identifiable rigid geometry explains, one
Gauss-Newton step over both lowers the residual sum of squares by

.. math::  \Delta = \| U^T P r \|^2, \qquad U \text{ an orthonormal basis of } P C,

and, for independent Gaussian residuals of a model that is right without compliances,

.. math::  F = \frac{\Delta / k}{(\|P r\|^2 - \Delta)/(n - a - k)}

follows Fisher's F distribution with ``(k, n - a - k)`` degrees of freedom (``a``, ``k`` the
ranks of ``A`` and ``P C``): Rao's score test, without a second fit. :func:`compliance_hint`
reports when the test rejects at ``level`` (1e-3) *and* the step would lower the training RMS
by at least ``min_gain`` (5 %): a significant effect can be too small to matter on a long log.
It is a hint to run the compliant model (``identify --compliance``, whose model comparison then
scores both by cross-validation), not a choice: a load-dependent error of another kind (a
backlash that sits on the side the load pushes it to, a bending link) passes the test too.

Priors: ``A`` holds every identified column, those a prior held at its mean too, so the test
asks whether the compliances explain what *no* identifiable geometry does (the nested models'
F test of the full rigid model against it plus compliances), not what a prior kept the
geometry from fitting; the gain it reports is the compliances' alone.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import stats

from adaptkin.calibration.geometric_directions import visible
from adaptkin.calibration.geometric_fit import GeometryFit
from adaptkin.calibration.geometric_lm import residuals
from adaptkin.calibration.geometric_sessions import SessionGeometry
from adaptkin.model.compliance import carried_mass
from adaptkin.model.geometric_model import GeometricModel
from adaptkin.model.geometry_parameters import available_parameters

__all__ = ["ComplianceTest", "compliance_hint", "compliance_test"]


@dataclass(frozen=True)
class ComplianceTest:
    """Result of :func:`compliance_test`.

    Attributes:
        joints: The joints whose compliances were tested (revolute chain joints with mass).
        step: The one-step estimate of each compliance [rad/Nm].
        std: Its standard deviation from the residual noise [rad/Nm] (of the minimum-norm
            step when the compliances' columns are dependent).
        effect: RMS over the observations of the prediction's change by each compliance's
            step alone beyond what the fitted columns explain, ``|(P C)_j step_j| / sqrt(K)``
            [m].
        rms: Training RMS over the kept observations of the residual's norm (a pose log's
            orientation rows weighted) now and after the step [m].
        f: The F statistic; ``dof`` its degrees of freedom.
        p_value: ``P(F' >= f)`` under the rigid model.
    """

    joints: list[str]
    step: np.ndarray
    std: np.ndarray
    effect: np.ndarray
    rms: tuple[float, float]
    f: float
    dof: tuple[int, int]
    p_value: float

    def to_dict(self) -> dict[str, object]:
        """JSON-ready fields."""
        return {"joints": self.joints, "step_rad_per_Nm": self.step.tolist(),
                "std_rad_per_Nm": self.std.tolist(),
                "effect_m": self.effect.tolist(), "rms_m": list(self.rms), "f": self.f,
                "dof": list(self.dof), "p_value": self.p_value}  # fmt: skip

    @property
    def gain(self) -> float:
        """Relative drop of the training RMS the step predicts."""
        return 1.0 - self.rms[1] / self.rms[0] if self.rms[0] > 0 else 0.0


def compliance_test(
    geometry: GeometricModel | SessionGeometry,
    fit: GeometryFit,
    q: np.ndarray,
    x: np.ndarray,
    R: np.ndarray | None = None,
    orientation_weight: float = 0.1,
    rcond: float = 1e-6,
    keep: np.ndarray | None = None,
) -> ComplianceTest | None:
    """The score test of the module docstring on ``fit`` (of ``geometry``) at the observations
    ``q``, ``x``, ``R`` that ``keep`` keeps (default ``fit.keep``: the fit's own observations;
    a subsample of them with the mask's rows). None when ``geometry`` has compliances already,
    the chain has no revolute joint with mass, the compliances do not move the prediction
    beyond the fitted columns, or too few rows remain. A
    :class:`~adaptkin.calibration.geometric_sessions.SessionGeometry` (several sessions, ``q``
    with their index column) is tested with compliances shared by the sessions."""
    one = geometry.geometry if isinstance(geometry, SessionGeometry) else geometry
    if any(p.kind == "compliance" for p in one.parameters) or one.deflecting:
        return None
    masses = carried_mass(one.torques.model)
    robot, joint_of = one.robot, {j.name: j.joint_id for j in one.chain}
    extra = [p.name for p in available_parameters(robot, one.frame)
             if p.kind == "compliance" and masses[joint_of[p.owner]] > 0.0]  # fmt: skip
    if not extra:
        return None
    extended_one = GeometricModel(robot, one.frame, one.names + extra, base=one.base,
                                  marker=one.marker, torques=one.torques)  # fmt: skip
    extended: GeometricModel | SessionGeometry = extended_one
    if isinstance(geometry, SessionGeometry):
        extended = SessionGeometry(extended_one, geometry.sessions, geometry.per_session)
    theta = np.zeros(extended.size)
    column = {name: k for k, name in enumerate(extended.names)}
    theta[[column[n] for n in geometry.names]] = fit.theta
    keep = np.asarray(fit.keep if keep is None else keep, dtype=bool)
    r, J = residuals(extended, theta, q[keep], x[keep], None if R is None else R[keep],  # type: ignore[arg-type]
                     orientation_weight)  # fmt: skip
    r, J = r.reshape(-1), J.reshape(-1, extended.size)
    A = J[:, [column[geometry.names[k]] for k in fit.identified]]
    C = J[:, [column[n] for n in extra]]
    Ua = _basis(A, rcond)
    pr, PC = r - Ua @ (Ua.T @ r), C - Ua @ (Ua.T @ C)
    # columns scaled to their norm before the projection: the ranks do not depend on units
    # (m/m, m/rad, m per rad/Nm); a compliance whose column the fitted ones explain is dropped
    # (a joint whose gravity torque is round-off, about a vertical axis, has none to test)
    scale = np.linalg.norm(C, axis=0)
    tiny = ~visible(scale)
    PC[:, tiny], scale[tiny] = 0.0, 1.0
    Uc, sc, Vt = np.linalg.svd(PC / scale, full_matrices=False)
    rank = int(np.sum(sc > rcond))
    n, a = len(r), Ua.shape[1]
    if rank == 0 or n - a - rank < 1:
        return None
    proj = Uc[:, :rank].T @ pr
    drop, rest = float(proj @ proj), float(pr @ pr)
    remain = max(rest - drop, 1e-300)
    f = (drop / rank) / (remain / (n - a - rank))
    step = (Vt[:rank].T @ (proj / sc[:rank])) / scale
    sigma2 = remain / (n - a - rank)
    std = np.sqrt(sigma2 * np.sum((Vt[:rank] / sc[:rank, None]) ** 2, axis=0)) / scale
    K = int(keep.sum())  # per observation, as the fit's RMS: sqrt(mean |e_k|^2)
    rms = (float(np.sqrt(r @ r / K)), float(np.sqrt((r @ r - drop) / K)))
    effect = np.linalg.norm(PC * step, axis=0) / np.sqrt(K)
    p_value = float(stats.f.sf(f, rank, n - a - rank))
    joints = [name.removesuffix(".compliance") for name in extra]
    return ComplianceTest(joints, step, std, effect, rms, f,
                          (rank, n - a - rank), p_value)  # fmt: skip


def compliance_hint(
    test: ComplianceTest | None, level: float = 1e-3, min_gain: float = 0.05
) -> str | None:
    """The suggestion to fit compliances when ``test`` rejects the rigid model at ``level`` and
    predicts at least ``min_gain`` lower training RMS; None otherwise."""
    if test is None or test.p_value >= level or test.gain < min_gain:
        return None
    order = np.argsort(-test.effect)[:4]
    largest = ", ".join(f"{test.joints[k]} {test.step[k] * 1e3:.2g} +- {test.std[k] * 1e3:.2g} "
                        f"mrad/Nm ({test.effect[k] * 1e3:.2g} mm)" for k in order)  # fmt: skip
    return (
        f"the residuals follow the joints' gravity torques: gravity compliances would lower "
        f"the training RMS from {test.rms[0] * 1e3:.3g} to {test.rms[1] * 1e3:.3g} mm at first "
        f"order (score test F = {test.f:.3g} on {test.dof[0]} and {test.dof[1]} degrees of "
        f"freedom, p = {test.p_value:.2g}; the largest at one step, with the RMS they move the "
        f"prediction by: {largest}); "
        "rerun with --compliance (identify_geometry(compliance=True)) to fit them and compare "
        "both models by cross-validation; a load-dependent error of another kind (backlash, a "
        "bending link) shows the same way"
    )


def _basis(A: np.ndarray, rcond: float) -> np.ndarray:
    """An orthonormal basis of the span of ``A``'s columns, each scaled to unit norm first
    (columns of round-off dropped); singular values below ``rcond`` are round-off too."""
    norms = np.linalg.norm(A, axis=0)
    kept = visible(norms)
    A = A[:, kept] / norms[kept]
    if A.shape[1] == 0:
        return np.zeros((A.shape[0], 0))
    U, s, _ = np.linalg.svd(A, full_matrices=False)
    return U[:, s > rcond * s[0]]
