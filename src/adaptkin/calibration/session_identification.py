"""Full-model calibration from several session logs, one tracker frame each (``adaptkin identify
--session A.csv --session B.csv``): :func:`identify_sessions`.

The model is :class:`adaptkin.calibration.geometric_sessions.SessionGeometry` on the preset's
parameters with the base (and, with ``marker_per_session``, the marker) per session; the fit
starts from each session registered on its own (:func:`~adaptkin.calibration.geometric_sessions.
registered_start`). The strength of the Gaussian priors on the shared joint kinds is chosen as
for one log (:mod:`adaptkin.calibration.geometric_identification`, step 2): ``folds``-fold
cross-validation over every session's observations (every ``folds``-th of each, so that each
fold holds part of every session), the lowest held-out position RMS wins; the model comparison
is the cross-validated RMS of each preset on the same folds with the chosen priors. Written:
``calibrated.urdf`` (the shared geometry), one ``frames_<session>.json`` per session (its base
and marker, :mod:`adaptkin.calibration.frames_file`) and ``report.json``.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
from threadpoolctl import threadpool_limits

from adaptkin.calibration.compliance_hint import ComplianceTest, compliance_hint, compliance_test
from adaptkin.calibration.frames_file import write_frames
from adaptkin.calibration.geometric_cross_validation import (
    PRIOR_SCALES,
    cross_validated_rms,
    prior_sigmas,
)
from adaptkin.calibration.geometric_fit import FitSettings, GeometryFit, fit_geometry, predict
from adaptkin.calibration.geometric_identification import log_arrays
from adaptkin.calibration.geometric_sessions import (
    SessionGeometry,
    registered_start,
    session_configurations,
)
from adaptkin.calibration.prior_choice import choose_prior
from adaptkin.calibration.result_checks import compliance_note, unconverged_warning
from adaptkin.calibration.urdf_export import write_calibrated_urdf
from adaptkin.exceptions import InvalidArgument
from adaptkin.io.logs import MeasurementLog
from adaptkin.model.geometric_model import GeometricModel
from adaptkin.model.geometry_parameters import MODELS, preset_names
from adaptkin.model.robot import Robot

__all__ = ["SessionIdentification", "identify_sessions"]


@dataclass
class SessionIdentification:
    """What :func:`identify_sessions` produces.

    Attributes:
        sessions: The combined model.
        fit: The final fit (combined ``theta``).
        names: The sessions' names (file stems), in order.
        prior_scale: The chosen prior scale (None: no prior).
        cv_by_scale: Cross-validated RMS [m] per prior scale tried.
        rms_by_session: Position RMS [m] of each session's observations at the fit.
        comparison: Cross-validated RMS [m] per model preset (the same folds, the chosen
            priors; empty when not asked).
        orientation_weight: ``w_R`` [m/rad] of the orientation rows (the settings' stated
            noise ratio); None for position logs.
        warnings: A prior scale left out of the choice because its fold fits stopped short
            (:func:`~adaptkin.calibration.geometric_cross_validation.choose_prior_scale`), a
            final fit that stopped at the step limit
            (:func:`~adaptkin.calibration.result_checks.unconverged_warning`), the
            compliances' note or, for a rigid model whose residuals follow the gravity torques,
            the suggestion to fit them (:mod:`adaptkin.calibration.compliance_hint`).
        compliance_test: That score test (None when the model has compliances).
    """

    sessions: SessionGeometry
    fit: GeometryFit
    names: list[str]
    prior_scale: float | None
    cv_by_scale: dict[str, float]
    rms_by_session: list[float]
    comparison: dict[str, float] = field(default_factory=dict)
    orientation_weight: float | None = None
    warnings: list[str] = field(default_factory=list)
    compliance_test: ComplianceTest | None = None

    def summary(self) -> dict[str, Any]:
        """JSON-ready results."""
        fit, names = self.fit, self.sessions.names
        return {
            "sessions": self.names,
            "parameters": names,
            "theta": fit.theta.tolist(),
            "std": fit.std.tolist(),
            "identified": [names[k] for k in fit.identified],
            "not_identified": [names[k] for k in fit.dependent],
            "condition_number": fit.condition,
            "residual_rms_m": fit.rms,
            "residual_rms_m_by_session": dict(zip(self.names, self.rms_by_session, strict=True)),
            "orientation_weight_m_per_rad": self.orientation_weight,
            "sigma_m": fit.sigma,
            "rejected": int((~fit.keep).sum()),
            "prior_scale": self.prior_scale,
            "cross_validated_rms_m_by_prior_scale": self.cv_by_scale,
            "cross_validated_rms_m_by_model": self.comparison,
            "iterations": fit.iterations,
            "converged": fit.converged,
            "warnings": self.warnings,
            "compliance_score_test": test.to_dict() if (test := self.compliance_test) else None,
        }

    def lines(self) -> list[str]:
        """The console summary."""
        fit, g = self.fit, self.sessions
        per = ", ".join(f"{n} {r * 1e3:.4f}" for n, r in zip(self.names, self.rms_by_session,
                                                               strict=True))  # fmt: skip
        own = "base and marker" if "marker" in g.per_session else "base"
        lines = [
            f"{len(self.names)} sessions, {own} per session: {len(fit.identified)} of "
            f"{g.size} parameters identified (condition {fit.condition:.3g})",
            f"fit RMS {fit.rms * 1e3:.4f} mm on {int(fit.keep.sum())} observations; by session "
            f"[mm]: {per}; priors: "
            + ("none" if self.prior_scale is None else f"{self.prior_scale} x default sigmas"),
        ]
        if self.comparison:
            best = min(self.comparison, key=self.comparison.__getitem__)
            lines.append(
                "cross-validated RMS by model [mm] (folds across every session): "
                + ", ".join(f"{k} {v * 1e3:.4f}" for k, v in self.comparison.items())
                + f" (best: {best})"
            )
        return lines

    def write(self, out: str | Path) -> list[str]:
        """Write ``calibrated.urdf``, ``frames_<session>.json`` per session and ``report.json``
        into ``out``; returns the names written."""
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        g, theta = self.sessions, self.fit.theta
        geometry = g.geometry
        assert geometry.robot.urdf_path is not None
        first = g.session_theta(theta, 0)  # the shared geometry is every session's
        origins = {j: o.homogeneous for j, o in geometry.origins(first).items()}
        write_calibrated_urdf(geometry.robot.urdf_path, out / "calibrated.urdf", origins)
        written = ["calibrated.urdf"]
        for s, name in enumerate(self.names):
            own = g.session_theta(theta, s)
            base = geometry.base_pose(own)
            write_frames(out / f"frames_{name}.json", base.translation,
                         pin.rpy.matrixToRpy(base.rotation), geometry.frame,
                         geometry.marker_position(own), geometry.compliance_values(own),
                         geometry.torques.urdf_path)  # fmt: skip
            written.append(f"frames_{name}.json")
        (out / "report.json").write_text(json.dumps(self.summary(), indent=2))
        return [*written, "report.json"]


def identify_sessions(
    robot: Robot,
    frame: str,
    logs: Sequence[MeasurementLog],
    names: Sequence[str],
    model: str = "full",
    marker_per_session: bool = False,
    settings: FitSettings | None = None,
    prior_scales: Sequence[float | None] = PRIOR_SCALES,
    folds: int = 5,
    compare: bool = True,
    compliance: bool = False,
) -> SessionIdentification:
    """Calibrate one geometry on several sessions (module docstring).

    Args:
        robot: The nominal robot (from a URDF file).
        frame: The frame that carries the marker.
        logs: One log per session (positions, optionally orientations, in its tracker frame).
        names: The sessions' names (distinct; they name the ``frames_<name>.json`` files).
        model: Preset of :data:`adaptkin.model.geometry_parameters.MODELS` (base and marker
            always included).
        marker_per_session: A marker of its own per session (a body mounted again).
        settings: Fit settings (their ``priors`` are replaced by the chosen ones).
        prior_scales: Prior scales to cross-validate; one value fixes it.
        folds: Cross-validation folds.
        compare: Also cross-validate every model preset (the model comparison).
        compliance: Add every revolute chain joint's gravity compliance, shared by the sessions
            (:func:`adaptkin.calibration.geometric_identification.identify_geometry`).

    Raises:
        InvalidArgument: Fewer than two sessions, names not distinct or not one per log, a
            session with too few observations, orientations in some sessions' logs only.
        NotIdentifiable: The data determine none of the parameters.
    """
    if len(logs) < 2 or len(names) != len(logs) or len(set(names)) != len(names):
        raise InvalidArgument(
            "logs", f"need two or more sessions with distinct names; got {list(names)}"
        )
    with threadpool_limits(limits=1, user_api="blas"):
        return _identify_sessions(robot, frame, logs, list(names), model, marker_per_session,
                                  settings or FitSettings(), prior_scales, folds,
                                  compare, compliance)  # fmt: skip


def _identify_sessions(
    robot: Robot, frame: str, logs: Sequence[MeasurementLog], names: list[str], model: str,
    marker_per_session: bool, settings: FitSettings, prior_scales: Sequence[float | None],
    folds: int, compare: bool, compliance: bool,
) -> SessionIdentification:  # fmt: skip
    arrays = [log_arrays(robot, log) for log in logs]
    for name, (q, _, _) in zip(names, arrays, strict=True):
        if len(q) < 2 * folds:
            raise InvalidArgument("logs", f"session {name}: {len(q)} measured samples; need "
                                  f"at least {2 * folds}")  # fmt: skip
    qs, xs = [a[0] for a in arrays], [a[1] for a in arrays]
    posed = [name for name, a in zip(names, arrays, strict=True) if a[2] is not None]
    if posed and len(posed) < len(names):
        others = [name for name in names if name not in posed]
        raise InvalidArgument("logs", f"sessions {posed} have orientations (rx, ry, rz) and "
                              f"{others} do not; give every session orientations or none "
                              "(drop the rx, ry, rz columns to fit positions only)")  # fmt: skip
    with_R = bool(posed)
    Rs = [a[2] for a in arrays] if with_R else None
    geometry = GeometricModel(robot, frame, preset_names(robot, frame, model, True, True,
                                                         compliance))  # fmt: skip
    per_session = ("base", "marker") if marker_per_session else ("base",)
    combined = SessionGeometry(geometry, len(logs), per_session)
    start = registered_start(combined, qs, xs, Rs, settings)  # type: ignore[arg-type]
    q_all, x_all = session_configurations(qs), np.vstack(xs)
    R_all: np.ndarray | None = None if Rs is None else np.concatenate(Rs)  # type: ignore[arg-type]
    session = np.concatenate([np.full(len(q), s) for s, q in enumerate(qs)])
    # every folds-th observation of each session: each fold holds part of every session
    held_out = [
        np.concatenate([np.flatnonzero(session == s)[k::folds] for s in range(len(qs))])
        for k in range(folds)
    ]
    data = (q_all, x_all, R_all)
    choice = choose_prior(combined, data, data, settings, prior_scales, folds,  # type: ignore[arg-type]
                          "interleaved", theta0=start, held_out=held_out)  # fmt: skip
    chosen, cv = choice.scale, choice.cv_by_scale
    final = replace(settings, priors=prior_sigmas(chosen))
    fit = fit_geometry(combined, q_all, x_all, R_all, final, theta0=start)  # type: ignore[arg-type]
    comparison: dict[str, float] = {}
    for preset in MODELS if compare else ():
        if preset == model and str(chosen) in cv:  # the same model, folds and priors
            comparison[preset] = cv[str(chosen)]
            continue
        other = SessionGeometry(
            GeometricModel(robot, frame, preset_names(robot, frame, preset, True, True,
                                                      compliance)),
            len(logs), per_session,
        )  # fmt: skip
        comparison[preset] = cross_validated_rms(
            other, q_all, x_all, R_all, final,  # type: ignore[arg-type]
            theta0=registered_start(other, qs, xs, Rs, settings),  # type: ignore[arg-type]
            held_out=held_out,
        )  # fmt: skip
    x_fit, _, _ = predict(combined, fit.theta, q_all)  # type: ignore[arg-type]
    errors = np.sum((x_fit - x_all) ** 2, axis=1)
    rms = [float(np.sqrt(np.mean(errors[session == s]))) for s in range(len(qs))]
    weight = None if R_all is None else final.orientation_weight
    stalled = unconverged_warning(fit, combined, final.max_iterations)
    noted = compliance_note(fit, combined)  # type: ignore[arg-type]
    test = compliance_test(combined, fit, q_all, x_all, R_all, final.orientation_weight,
                           final.rcond)  # fmt: skip
    notes = (choice.note, stalled, noted, compliance_hint(test))
    warnings = [note for note in notes if note is not None]
    return SessionIdentification(combined, fit, names, chosen, cv, rms, comparison, weight,
                                 warnings, test)  # fmt: skip
