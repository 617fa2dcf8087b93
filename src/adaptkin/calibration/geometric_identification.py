r"""Full-model calibration from a measurement log: the batch fit, priors chosen by
cross-validation, and the comparison of models a user needs to pick one.

:func:`identify_geometry` takes a log (static postures, one row per pose, or samples of a
motion; positions ``x, y, z`` [m] in the tracker frame and, for 6-D pose logs, the orientation
``rx, ry, rz`` as a rotation vector [rad] in the same frame) and:

1. fits the selected model (:func:`adaptkin.calibration.geometric_fit.fit_geometry`: base and
   marker registration, pivoted-QR identifiability, Levenberg-Marquardt on the identified
   columns, under priors the informative ones only, robust rejection);
2. chooses the strength of Gaussian priors on the translation, rotation and offset parameters
   (MAP) by ``folds``-fold cross-validation over the observations: ``sigma_kind = scale *
   PRIOR_SIGMAS[kind]`` for each ``scale`` of ``prior_scales`` (None: no prior), the lowest
   held-out position RMS among the scales whose fold fits all converged wins
   (:func:`~adaptkin.calibration.geometric_cross_validation.choose_prior_scale`; a scale left
   out for that is named in the warnings), and the final fit uses it. With ``prior_log``
   (another session of the same arm), the scale is instead the one whose fit on the whole log
   has the lowest position RMS on that session: cross-validation within one session cannot see
   what changes from session to session (docs/real-data.md, "Every session as the training
   session");
3. compares the models ``translations``, ``offsets`` and ``full`` (with the same base,
   marker and compliance choice, and with ``compliance`` the selected model without it too) by
   the same cross-validation, so that the report says which model the data support;
4. says, for each parameter the data leave dependent, which data would make it identifiable
   (:func:`adaptkin.calibration.geometric_hints.dependent_hints`);
5. on a tree, lists the end links off the measured branch that the calibrated URDF moves
   (:func:`adaptkin.model.branches.off_branch_motion`; empty unless a shared parameter had to
   carry a direction: the fit takes the measured branch's own parameters first);
6. for a 6-D pose log, reads the noise ratio of position and orientation rows off the final
   fit's residuals (:func:`adaptkin.calibration.noise_ratio.residual_ratio`) and warns when the
   stated orientation weight is more than :data:`~adaptkin.calibration.noise_ratio.
   WEIGHT_MISMATCH` times off it (:meth:`~adaptkin.calibration.noise_ratio.NoiseRatio.
   weight_warning`); with ``orientation_weight="auto"`` the weight is first estimated on the log
   (:func:`adaptkin.calibration.noise_ratio.estimate_orientation_weight`: plain fits of the
   selected model until the ratio settles) and used for every fit that follows;
7. when the model has no gravity compliance, tests whether the rigid fit's residuals follow
   the joints' gravity torques (:mod:`adaptkin.calibration.compliance_hint`: a score test, no
   second fit) and, when they do, suggests ``compliance=True`` in the warnings.

Cross-validation folds are contiguous stretches of the log when it is a motion (successive
samples nearly the same configuration: :func:`fold_kind`), so that a fold is scored on
configurations its fit did not see nearby, and every ``folds``-th observation for static
postures. Cross-validation uses at most about ``max_cv`` observations (evenly decimated: every
``K // max_cv``-th), so that long logs stay fast; the final fit uses all of them (the default,
500, leaves a 6-D pose fit of the full model 3000 rows for its 63 parameters; the score test
of step 7 uses the same observations). The comparison reuses the prior-scale cross-validation
of the selected model at the chosen scale (the same fits).
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import pinocchio as pin
from threadpoolctl import threadpool_limits

from adaptkin.calibration.compliance_hint import ComplianceTest, compliance_hint, compliance_test
from adaptkin.calibration.frames_file import Frames, write_frames
from adaptkin.calibration.geometric_cross_validation import (
    MOTION_STEP_RATIO,
    PRIOR_SCALES,
    cross_validated_rms,
    fold_kind,
    prior_sigmas,
)
from adaptkin.calibration.geometric_fit import (
    PRIOR_SIGMAS,
    FitSettings,
    GeometryFit,
    fit_geometry,
    predict,
)
from adaptkin.calibration.geometric_hints import dependent_hints
from adaptkin.calibration.noise_ratio import (
    NoiseRatio,
    estimate_orientation_weight,
    residual_ratio,
    stated_weight,
)
from adaptkin.calibration.prior_choice import choose_prior
from adaptkin.calibration.result_checks import (
    compliance_note,
    geometric_result_warnings,
    tool_frame_note,
    torques_note,
    turns_the_frame,
    unconverged_warning,
)
from adaptkin.calibration.urdf_export import write_calibrated_urdf
from adaptkin.exceptions import InvalidArgument
from adaptkin.io.logs import MeasurementLog, log_arrays
from adaptkin.model.branches import BranchMotion, off_branch_motion
from adaptkin.model.geometric_model import GeometricModel
from adaptkin.model.geometry_parameters import MODELS, preset_names
from adaptkin.model.robot import Robot

__all__ = [
    "MOTION_STEP_RATIO", "GeometricIdentification", "cross_validated_rms", "fold_kind",
    "identify_geometry", "log_arrays",
]  # fmt: skip


@dataclass
class GeometricIdentification:
    """Everything :func:`identify_geometry` produces.

    Attributes:
        geometry: The model fitted.
        fit: The final fit, on every observation.
        prior_scale: The chosen prior scale (None: no prior).
        cv_by_scale: Cross-validated RMS [m] per prior scale tried (empty when the scale was
            fixed or chosen on ``prior_log``).
        folds: The cross-validation's folds, :func:`fold_kind` of the log: ``"blocked"``
            (contiguous stretches of a motion) or ``"interleaved"`` (static postures).
        warnings: What makes the calibration doubtful
            (:func:`adaptkin.calibration.result_checks.geometric_result_warnings`).
        orientation_weight: ``w_R`` [m/rad] of the orientation rows of every fit; None for a
            position log.
        noise_ratio: For a pose log, the noise of position and orientation rows read off the
            final fit's residuals (with ``weight_estimated``, the estimate the fits used).
        weight_estimated: ``orientation_weight`` was estimated (``"auto"``), not stated.
        compliance_test: A rigid fit's score test for gravity compliances
            (:mod:`adaptkin.calibration.compliance_hint`; None when the model has them).
        comparison: Cross-validated RMS [m] per model preset (with the chosen priors).
        observations: Measured samples used.
        hints: For each parameter the data leave dependent, which data would make it
            identifiable (:func:`adaptkin.calibration.geometric_hints.dependent_hints`).
        off_branch: End links off the measured branch that the calibrated URDF moves
            (:func:`adaptkin.model.branches.off_branch_motion`): empty unless a parameter
            shared with other branches of a tree had to carry an identified direction.
    """

    geometry: GeometricModel
    fit: GeometryFit
    prior_scale: float | None
    cv_by_scale: dict[str, float]
    comparison: dict[str, float]
    observations: int
    hints: dict[str, str] = field(default_factory=dict)
    off_branch: list[BranchMotion] = field(default_factory=list)
    prior_choice: str = "cross-validation"
    prior_log_rms_by_scale: dict[str, float] = field(default_factory=dict)
    folds: str = "interleaved"
    warnings: list[str] = field(default_factory=list)
    orientation_weight: float | None = None
    noise_ratio: NoiseRatio | None = None
    weight_estimated: bool = False
    compliance_test: ComplianceTest | None = None

    def summary(self) -> dict[str, Any]:
        """JSON-ready results."""
        fit, names = self.fit, self.geometry.names
        return {
            "parameters": names,
            "theta": fit.theta.tolist(),
            "std": fit.std.tolist(),
            "identified": [names[k] for k in fit.identified],
            "not_identified": [names[k] for k in fit.dependent],
            "moves_with": {
                names[k]: {names[j]: c for j, c in combo.items()}
                for k, combo in fit.combinations.items()
            },
            "fitted": [names[k] for k in fit.fitted],
            "weak": {names[k]: ratio for k, ratio in fit.weak.items()},
            "hints": self.hints,
            "condition_number": fit.condition,
            "residual_rms_m": fit.rms,
            "sigma_m": fit.sigma,
            "rejected": int((~fit.keep).sum()),
            "iterations": fit.iterations,
            "converged": fit.converged,
            "observations": self.observations,
            "prior_scale": self.prior_scale,
            "prior_choice": self.prior_choice,
            "prior_log_rms_m_by_prior_scale": self.prior_log_rms_by_scale,
            "cross_validation_folds": self.folds,
            "warnings": self.warnings,
            "cross_validated_rms_m_by_prior_scale": self.cv_by_scale,
            "cross_validated_rms_m_by_model": self.comparison,
            "off_branch": [m.to_dict() for m in self.off_branch],
            "orientation_weight_m_per_rad": self.orientation_weight,
            "orientation_weight_estimated": self.weight_estimated,
            "noise_ratio": None if self.noise_ratio is None else self.noise_ratio.to_dict(),
            "compliance_rad_per_Nm": self.geometry.compliance_values(fit.theta),
            "compliance_score_test": test.to_dict() if (test := self.compliance_test) else None,
        }

    def lines(self) -> list[str]:
        """The console summary."""
        fit = self.fit
        best = min(self.comparison, key=self.comparison.__getitem__) if self.comparison else ""
        out = [
            f"{len(fit.identified)} of {self.geometry.size} parameters identified "
            f"(condition {fit.condition:.3g}); {len(fit.dependent)} kept by the data at the "
            "nominal (see report.json: moves_with, hints)",
            f"fit RMS {fit.rms * 1e3:.4f} mm on {int(fit.keep.sum())} of {self.observations} "
            f"observations; priors: "
            + ("none" if self.prior_scale is None else f"{self.prior_scale} x default sigmas")
            + f" ({self.prior_choice})",
        ]
        if self.noise_ratio is not None and self.orientation_weight is not None:
            out.append(self.noise_ratio.line(self.orientation_weight, self.weight_estimated))
        if fit.weak:
            out.append(
                f"{len(fit.weak)} identifiable but held at the prior mean (the data determine "
                "them worse than their prior): "
                + ", ".join(
                    f"{self.geometry.names[k]} ({v:.2g} sigma)" for k, v in fit.weak.items()
                )
            )
        if self.comparison:
            out.append(
                f"cross-validated RMS by model [mm] ({self.folds} folds): "
                + ", ".join(f"{k} {v * 1e3:.4f}" for k, v in self.comparison.items())
                + f" (best: {best})"
            )
        out += [f"other branch moved: {m.line()}" for m in self.off_branch]
        return out

    def write(self, out: str | Path, world_link: str | None = None) -> list[str]:
        """Write ``calibrated.urdf``, ``frames.json`` and ``report.json`` into ``out``; with
        ``world_link``, the URDF also gets that link as its new root, fixed at the calibrated
        base pose (the tracker frame), and ``frames.json``'s base is then the identity: the pose
        of *that* URDF's root in the tracker frame, so that the two files together always
        predict the measurements (the base is not applied twice)."""
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        geometry, theta = self.geometry, self.fit.theta
        assert geometry.robot.urdf_path is not None
        origins = {j: o.homogeneous for j, o in geometry.origins(theta).items()}
        base = geometry.base_pose(theta)
        extra = {}
        if world_link is not None:
            extra = {
                "world_link": world_link,
                "base_xyz": base.translation,
                "base_rpy": pin.rpy.matrixToRpy(base.rotation),
            }
        write_calibrated_urdf(geometry.robot.urdf_path, out / "calibrated.urdf", origins, **extra)
        root = pin.SE3.Identity() if world_link is not None else base  # of the URDF written
        write_frames(
            out / "frames.json", root.translation, pin.rpy.matrixToRpy(root.rotation),
            geometry.frame, geometry.marker_position(theta), geometry.compliance_values(theta),
            geometry.torques.urdf_path,
        )  # fmt: skip
        (out / "report.json").write_text(json.dumps(self.summary(), indent=2))
        return ["calibrated.urdf", "frames.json", "report.json"]


def identify_geometry(
    robot: Robot,
    frame: str,
    log: MeasurementLog,
    model: str = "full",
    base: bool = True,
    marker: bool = True,
    params: Sequence[str] | None = None,
    settings: FitSettings | None = None,
    prior_scales: Sequence[float | None] = PRIOR_SCALES,
    compare: bool = True,
    folds: int = 5,
    max_cv: int = 500,
    prior_log: MeasurementLog | None = None,
    frames: Frames | None = None,
    orientation_weight: float | str | None = None,
    compliance: bool = False,
    torques: Robot | None = None,
) -> GeometricIdentification:
    """Calibrate the full model on a log (module docstring).

    Args:
        robot: The nominal robot (from a URDF file).
        frame: The frame that carries the marker.
        log: The measurements (positions, optionally orientations).
        model: Preset of :data:`adaptkin.model.geometry_parameters.MODELS`.
        base, marker: Also fit the base pose and the marker.
        params: Explicit names or globs instead of the preset.
        settings: Fit settings (their ``priors`` are replaced by the chosen ones).
        prior_scales: Prior scales to cross-validate; one value fixes it.
        compare: Also cross-validate the other presets.
        folds: Cross-validation folds.
        max_cv: Most observations used by the cross-validation.
        prior_log: Another session of the same arm (same joints and tracker) on which to
            choose the prior scale instead of cross-validation (module docstring, step 2).
        frames: A previous calibration's ``frames.json``
            (:func:`adaptkin.calibration.frames_file.read_frames`): the base pose and the
            marker start there instead of at the identity and the frame's origin, and its
            gravity compliances are the model's nominal ones. With
            ``params=["base.*"]`` and ``robot`` its ``calibrated.urdf``, this re-registers the
            tracker after it moved, the arm's geometry and the marker kept.
        orientation_weight: ``w_R`` [m/rad] of a pose log's orientation rows, the noise ratio
            ``sigma_position / sigma_orientation`` (default: ``settings``', 0.1); ``"auto"``
            estimates it from the log (module docstring, step 6).
        compliance: Add the gravity compliance of every revolute chain joint to the preset
            (``<joint>.compliance`` [rad/Nm], :mod:`adaptkin.model.geometry_parameters`): an
            offset proportional to the joint's gravity torque, from the URDF's inertias. Not
            a URDF quantity: ``calibrated.urdf`` leaves it out, ``frames.json`` has it.
        torques: The robot whose gravity torques deflect the joints (default ``robot``): with
            ``frames`` holding compliances and ``robot`` their calibrated URDF, the URDF they
            were calibrated from (their torques; with the calibrated URDF's own, the model is
            off by second-order terms, and a warning says so).

    Raises:
        InvalidArgument: A log without positions or too few observations for the folds;
            ``orientation_weight`` not > 0 and not ``"auto"``, or ``"auto"`` for a log without
            orientations.
        NotIdentifiable: The data determine none of the selected parameters.
    """
    if frames is not None and frames.marker_frame != frame:
        raise InvalidArgument(
            "frames", f"its marker is in {frames.marker_frame!r}, the task frame is {frame!r}"
        )
    settings, estimate = stated_weight(settings or FitSettings(), orientation_weight)
    # one BLAS thread: the fits' products are tall and thin, and two OpenBLAS threads made the
    # 10 001-sample benchmark of docs/performance.md 1.6 times slower even on an idle 2-core
    # machine (11.2-12.5 s against 7.1 s)
    with threadpool_limits(limits=1, user_api="blas"):
        return _identify(robot, frame, log, model, base, marker, params, settings, prior_scales,
                         compare, folds, max_cv, prior_log, frames, estimate,
                         compliance, torques)  # fmt: skip


def _identify(
    robot: Robot, frame: str, log: MeasurementLog, model: str, base: bool, marker: bool,
    params: Sequence[str] | None, settings: FitSettings, prior_scales: Sequence[float | None],
    compare: bool, folds: int, max_cv: int, prior_log: MeasurementLog | None,
    frames: Frames | None, estimate_weight: bool, compliance: bool, torques: Robot | None,
) -> GeometricIdentification:  # fmt: skip
    """:func:`identify_geometry`'s work."""
    q, x, R = log_arrays(robot, log)
    if estimate_weight and R is None:
        raise InvalidArgument("orientation_weight", "'auto' needs a 6-D pose log (rx, ry, rz "
                              f"columns); this one has {', '.join(log.axes)}")  # fmt: skip
    if len(q) < 2 * folds:
        raise InvalidArgument("log", f"{len(q)} measured samples; need at least {2 * folds}")
    start: dict[str, Any] = {"torques": torques}
    if frames is not None:
        start.update(base=pin.SE3(pin.rpy.rpyToMatrix(*frames.base_rpy), frames.base_xyz),
                     marker=frames.marker_xyz, compliance=frames.compliance)  # fmt: skip

    def preset(name: str, with_compliance: bool = compliance) -> list[str]:
        return preset_names(robot, frame, name, base, marker, with_compliance)

    geometry = GeometricModel(robot, frame, list(params) if params else preset(model), **start)
    estimated = None
    if estimate_weight:
        estimated = estimate_orientation_weight(geometry, q, x, R, settings)
        settings = replace(settings, orientation_weight=estimated.weight)
    if not any(p.kind in PRIOR_SIGMAS for p in geometry.parameters):
        prior_scales = (None,)  # no parameter a prior acts on (the base and the marker alone)
    kind = fold_kind(q)
    stride = max(1, len(q) // max_cv)
    qc, xc, Rc = q[::stride], x[::stride], None if R is None else R[::stride]
    prior_data = None if prior_log is None else log_arrays(robot, prior_log)[:2]
    choice = choose_prior(geometry, (q, x, R), (qc, xc, Rc), settings, prior_scales, folds, kind,
                          prior_data)  # fmt: skip
    chosen, cv = choice.scale, choice.cv_by_scale
    final = replace(settings, priors=prior_sigmas(chosen))
    fit = choice.fit or fit_geometry(geometry, q, x, R, final)
    comparison: dict[str, float] = {}
    if compare and not params:
        variants = [(name, preset(name)) for name in MODELS]
        variants += [(f"{model} without compliance", preset(model, False))] * compliance
        for name, names in variants:
            if name == model and str(chosen) in cv:  # the same model, data and priors
                comparison[name] = cv[str(chosen)]
                continue
            candidate = GeometricModel(robot, frame, names, **start)
            comparison[name] = cross_validated_rms(candidate, qc, xc, Rc, final, folds, kind)
    orientation = None if R is None else final.orientation_weight
    hints = dependent_hints(geometry, fit.theta, qc, fit.identified, fit.dependent, orientation,
                            final.rcond)  # fmt: skip
    named = {geometry.names[k]: text for k, text in hints.items()}
    off_branch = off_branch_motion(robot, geometry.robot_at(fit.theta), frame)
    x_fit, _, _ = predict(geometry, fit.theta, q)
    unturned = R is not None and not turns_the_frame(geometry)
    warnings = geometric_result_warnings(fit.sigma, x - x_fit, fit.keep, x, len(fit.identified),
                                         unturned)  # fmt: skip
    stalled = unconverged_warning(fit, geometry, final.max_iterations)
    test = compliance_test(geometry, fit, qc, xc, Rc, final.orientation_weight, final.rcond,
                           fit.keep[::stride])  # fmt: skip
    notes = (choice.note, stalled, compliance_note(fit, geometry), tool_frame_note(fit, geometry),
             compliance_hint(test), torques_note(frames, geometry.torques.urdf_path))  # fmt: skip
    warnings += [note for note in notes if note is not None]
    ratio = estimated
    if R is not None and ratio is None:
        try:  # the final fit's ratio, for the report and the weight warning
            ratio = residual_ratio(geometry, fit, q, x, R, final.orientation_weight)
        except InvalidArgument:  # noise-free data, or unweighted orientation rows: none to read
            ratio = None
        warning = None if ratio is None else ratio.weight_warning(final.orientation_weight)
        warnings += [] if warning is None else [warning]
    return GeometricIdentification(geometry, fit, chosen, cv, comparison, len(q), named,
                                   off_branch, choice.how, choice.on_log_by_scale, kind, warnings,
                                   None if R is None else final.orientation_weight, ratio,
                                   estimated is not None, test)  # fmt: skip
