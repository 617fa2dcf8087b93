"""What a calibration report shows, as data: residuals, combinations, identifiability, held-out
error and the joint ranges learned on and validated on.

:class:`CalibrationReport` is filled by :func:`identification_report` (``adaptkin identify``,
from a log) or by :func:`adaptkin.arms.simulation_report.simulation_report` (``adaptkin
simulate``) and drawn as one self-contained page by
:func:`adaptkin.views.report_html.write_report` (``report.html``). Lengths in [m] here; the page
prints millimetres.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from adaptkin.calibration.joint_ranges import joint_ranges, range_warnings
from adaptkin.calibration.log_identification import Identification
from adaptkin.calibration.log_validation import log_position_errors
from adaptkin.io.logs import MeasurementLog
from adaptkin.model.robot import Robot
from adaptkin.model.task import Task

__all__ = ["CalibrationReport", "Combination", "identification_report"]


@dataclass(frozen=True)
class Combination:
    """An identified parameter or combination.

    Attributes:
        name: Its name or its combination text (``"elbow_joint.x +1 d(wrist_1_joint.x)"``).
        nominal: Nominal value [unit].
        value: Identified value [unit].
        std: Standard deviation [unit]; NaN when the estimator gives none (online estimate).
        status: ``"alone"``, ``"combination"``, ... (empty when not known).
        error: ``value - truth`` [unit] when the truth is known (simulation), else NaN.
        unit: ``"m"`` (translations) or ``"rad"`` (rotations and revolute joint offsets of the
            full geometric model).
    """

    name: str
    nominal: float
    value: float
    std: float = float("nan")
    status: str = ""
    error: float = float("nan")
    unit: str = "m"


@dataclass
class CalibrationReport:
    """Everything ``report.html`` shows.

    Attributes:
        title: Page title, e.g. ``"adaptkin identify: ur5_logs/train.csv"``.
        task: One line: frame, axes, joints.
        time: Time of each residual sample (K,) [s].
        residual_before: Position residual ``|x - x_model(q)|`` of the nominal model (K,) [m].
        residual_after: The same for the calibrated model (K,) [m].
        combinations: The identified parameters or combinations.
        identifiability: Lines on what the data determine (rank, base parameters, hints).
        held_out: ``{model: (rms, max)}`` [m] on held-out data; empty without.
        held_out_note: What the held-out data are (``"200 random configurations ..."``).
        learned_ranges: ``{joint: (min, max)}`` over the training data [rad or m].
        held_out_ranges: The same over the held-out data.
        notes: Other lines to print.
        model_comparison: Cross-validated position RMS [m] per model preset (the full
            geometric model's identification); empty when not computed.
        prior_comparison: Cross-validated position RMS [m] per prior scale tried (``"None"``:
            no prior); empty when not computed.
        prior_choice: The prior the final fit used (one line), or empty.
    """

    title: str
    task: str
    time: np.ndarray
    residual_before: np.ndarray
    residual_after: np.ndarray
    combinations: list[Combination]
    identifiability: list[str]
    held_out: dict[str, tuple[float, float]] = field(default_factory=dict)
    held_out_note: str = ""
    learned_ranges: dict[str, tuple[float, float]] = field(default_factory=dict)
    held_out_ranges: dict[str, tuple[float, float]] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)
    model_comparison: dict[str, float] = field(default_factory=dict)
    prior_comparison: dict[str, float] = field(default_factory=dict)
    prior_choice: str = ""

    @property
    def range_warnings(self) -> list[str]:
        """The joints the held-out data move outside the learned ranges
        (:func:`adaptkin.calibration.joint_ranges.range_warnings`)."""
        return range_warnings(self.learned_ranges, self.held_out_ranges)


def identification_report(
    ident: Identification,
    robot: Robot,
    task: Task,
    log: MeasurementLog,
    validation: dict[str, dict[str, float]] | None = None,
    held_out_log: MeasurementLog | None = None,
    title: str = "adaptkin identify",
) -> CalibrationReport:
    """The report of :func:`adaptkin.calibration.log_identification.identify_from_log`.

    Args:
        ident: The identification.
        robot: The nominal robot.
        task: Its task (frame, axes, logged joints used).
        log: The training log (residuals and learned joint ranges, over every logged joint).
        validation: :func:`~adaptkin.calibration.log_validation.validate_on_log` of the
            held-out log, if any.
        held_out_log: The held-out log (its joint ranges).
        title: Page title.
    """
    parameters = ident.parameters
    x = log.x[:, [log.axes.index(a) for a in task.axes]]
    measured = np.all(np.isfinite(x), axis=1)  # the samples log_position_errors uses
    before = log_position_errors(robot, parameters, task, parameters.nominal, log)
    after = log_position_errors(robot, parameters, task, ident.calibrated, log)
    fit = ident.absolute_fit
    status = ident.status(fit)
    combinations = [
        Combination(name, float(parameters.nominal[k]), float(fit.phi[k]), float(fit.std[k]),
                    status[k])
        for k, name in enumerate(parameters.names)
    ]  # fmt: skip
    lines = [
        f"{fit.rank} of {len(parameters)} directions determined from absolute positions, "
        f"{ident.windows_fit.rank} from window differences",
        f"residual std {fit.sigma * 1e3:.4f} mm on the kept samples; "
        f"{int((~fit.keep).sum())} rejected as outliers (> 5 MAD)",
    ]
    lines += [f"{name}: {hint}" for name, hint in ident.hints.items()]
    held_out = {m: (v["rms"], v["max"]) for m, v in (validation or {}).items()}
    return CalibrationReport(
        title=title,
        task=f"frame {task.frame}, axes {','.join(task.axes)}, joints {', '.join(task.joints)}",
        time=log.t[measured],
        residual_before=before,
        residual_after=after,
        combinations=combinations,
        identifiability=lines,
        held_out=held_out,
        held_out_note="" if held_out_log is None else f"held-out log {held_out_log.path}",
        learned_ranges=joint_ranges(log.joints, log.q),
        held_out_ranges={} if held_out_log is None
        else joint_ranges(held_out_log.joints, held_out_log.q),
    )  # fmt: skip
