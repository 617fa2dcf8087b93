r"""What ``adaptkin plan`` computes, as library functions: the measurement model of a task, a
posture plan, and the predicted accuracy of given postures or a trajectory.

* :func:`measurement_model`: the model a calibration would fit. ``model="translations"``
  without base or marker is the translation model (:class:`~adaptkin.model.parameters.
  ParameterSet`, :class:`~adaptkin.model.regressor.KinematicRegressor`) on the base parameters
  of :func:`adaptkin.calibration.identifiability.analyse` (what ``adaptkin identify`` and
  ``adaptkin simulate`` estimate); any other choice is the full geometric model
  (:class:`~adaptkin.model.geometric_model.GeometricModel`, presets ``translations``,
  ``offsets``, ``full``, ``base``, ``marker``; what ``--model offsets|full`` fits), linearised
  at the nominal model (``theta = 0``) or a given estimate.
* :func:`plan_postures`: candidates (:func:`adaptkin.calibration.posture_design.
  candidate_postures`), the identified combinations over them, the D-optimal choice
  (:func:`~adaptkin.calibration.posture_design.d_optimal_design`) or the I-optimal one
  (:func:`~adaptkin.calibration.posture_i_optimal.i_optimal_design`: the D-optimal one refined
  for the predicted held-out error), or, with ``prior_draws``, the pseudo-Bayesian D-optimal
  one (:mod:`adaptkin.calibration.posture_prior`: the mean log det over draws of the true
  geometry), and its predicted accuracy
  (:func:`adaptkin.calibration.information.predict_accuracy`) beside that of the first ``N``
  candidates (a random design of the same size) -> :class:`PosturePlan`; with a prior, also
  the predicted held-out error under it (over :data:`PREDICTION_DRAWS` draws other than the
  design's).
* :func:`evaluate_configurations`: the predicted accuracy of configurations the user gives
  (a posture list or a trajectory's samples).

With ``given`` postures (already measured: a session whose calibration left directions weakly
determined), :func:`plan_postures` designs the ``N`` postures that best *add* to them: the
criterion is that of the whole set (:mod:`adaptkin.calibration.posture_design`, "Augmenting
measured postures"), the predictions are those of the whole set (and of a random addition of
the same size), and :attr:`PosturePlan.given_prediction` is the given postures' own.

Held-out configurations: ``held_out`` seeded uniform draws of the task's joints within their
limits (:func:`~adaptkin.calibration.identifiability.random_configurations`, seed
``seed + HELD_OUT_SEED``), the set the prediction's RMS is over.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin

from adaptkin.calibration.frames_file import Frames
from adaptkin.calibration.identifiability import analyse, chain_parameter_names
from adaptkin.calibration.identifiability import random_configurations as draw
from adaptkin.calibration.information import (
    AccuracyPrediction,
    GeometricJacobian,
    MeasurementJacobian,
    TranslationJacobian,
    fit_representatives,
    information_blocks,
    predict_accuracy,
    structural_columns,
)
from adaptkin.calibration.posture_design import (
    PostureDesign,
    candidate_postures,
    d_optimal_design,
    log_det,
)
from adaptkin.calibration.posture_i_optimal import held_out_weight, i_optimal_design
from adaptkin.calibration.posture_prior import prior_blocks, prior_draws, prior_prediction
from adaptkin.calibration.self_collision import SelfCollision
from adaptkin.calibration.validation import HELD_OUT_SEED
from adaptkin.exceptions import InvalidArgument
from adaptkin.model.geometric_model import GeometricModel
from adaptkin.model.geometry_parameters import preset_names
from adaptkin.model.parameters import ParameterSet
from adaptkin.model.robot import Robot
from adaptkin.model.task import Task

__all__ = [
    "POSTURE_CRITERIA",
    "PREDICTION_DRAWS",
    "PosturePlan",
    "evaluate_configurations",
    "held_out_configurations",
    "measurement_model",
    "plan_postures",
    "postures_csv",
]


#: Criteria of :func:`plan_postures`: D-optimality, I-optimality (the predicted held-out error).
POSTURE_CRITERIA = ("logdet", "heldout")
#: Draws of the prior behind a plan's predicted held-out error under the prior (seeded
#: ``seed + 1``: not the design's draws).
PREDICTION_DRAWS = 32


def measurement_model(
    robot: Robot,
    task: Task,
    model: str = "translations",
    base: bool = False,
    marker: bool = False,
    params: Sequence[str] | None = None,
    theta: np.ndarray | None = None,
    frames: Frames | None = None,
    compliance: bool = False,
    torques: Robot | None = None,
) -> MeasurementJacobian:
    """The model of a calibration of ``task`` (module docstring); ``frames`` (a calibration's
    ``frames.json``, full geometric model) places the nominal base pose and marker there, so
    that a plan for a calibrated arm is linearised where it is (the marker's offset from the
    last joint's axis makes that joint's tilts visible), and its gravity compliances deflect
    the model (their torques from ``torques``, default ``robot``: the URDF they were
    calibrated from). ``compliance`` adds the preset's compliances to the calibration
    planned for (:func:`adaptkin.model.geometry_parameters.preset_names`).

    Raises:
        InvalidArgument: Unknown preset.
        NotIdentifiable: The translation selection identifies nothing with this task.
        ParameterNotFound: A pattern of ``params`` matches nothing.
    """
    if model == "translations" and not (base or marker or compliance) and frames is None:
        names = list(params) if params else chain_parameter_names(robot, task.frame)
        report = analyse(robot, ParameterSet(robot, names), task)
        return TranslationJacobian(robot, ParameterSet(robot, report.base_parameters), task)
    patterns = list(params) if params else preset_names(robot, task.frame, model, base, marker,
                                                         compliance)  # fmt: skip
    start: dict[str, Any] = {"torques": torques}
    if frames is not None:
        if frames.marker_frame != task.frame:
            raise InvalidArgument(
                "frames", f"its marker is in {frames.marker_frame!r}, the task frame is "
                f"{task.frame!r}"
            )  # fmt: skip
        start.update(base=pin.SE3(pin.rpy.rpyToMatrix(*frames.base_rpy), frames.base_xyz),
                     marker=frames.marker_xyz, compliance=frames.compliance)  # fmt: skip
    geometry = GeometricModel(robot, task.frame, patterns, **start)
    return GeometricJacobian(geometry, theta, orientation=task.has_orientation)


def held_out_configurations(robot: Robot, task: Task, count: int, seed: int) -> np.ndarray:
    """The held-out set of a prediction (module docstring)."""
    return draw(robot, task, count, seed + HELD_OUT_SEED)


@dataclass(frozen=True)
class PosturePlan:
    """A posture plan and its predicted accuracy.

    Attributes:
        joints: The task's joints (the CSV's header).
        postures: Chosen active-joint positions (N, n) [rad or m].
        configurations: The same as full configurations (N, nq).
        design: The optimiser's result (indices into the candidates).
        prediction: Predicted accuracy of the plan.
        random_prediction: Predicted accuracy of the first ``N`` candidates (a random plan).
        candidates: Number of candidates; ``collision_checked``: whether they were checked.
        prior_draws: Draws of the prior the design averaged over (0: at the nominal model).
        prior_held_out_rms: With a prior, the predicted held-out error under it [m]
            (:func:`adaptkin.calibration.posture_prior.prior_prediction`); None without.
        given: Postures already measured that the plan adds to (0: none); ``prediction``,
            ``random_prediction`` and ``prior_held_out_rms`` are then of the whole set.
        given_prediction: Predicted accuracy of the given postures alone (None: none given,
            or they do not determine every combination).
    """

    joints: tuple[str, ...]
    postures: np.ndarray
    configurations: np.ndarray
    design: PostureDesign
    prediction: AccuracyPrediction
    random_prediction: AccuracyPrediction
    candidates: int
    collision_checked: bool
    prior_draws: int = 0
    prior_held_out_rms: float | None = None
    given: int = 0
    given_prediction: AccuracyPrediction | None = None

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready plan: joints, postures, both predictions, the optimiser's figures."""
        return {
            "joints": list(self.joints),
            "postures": self.postures.tolist(),
            "candidates": self.candidates,
            "collision_checked": self.collision_checked,
            "exchanges": self.design.exchanges,
            "log_det_greedy": self.design.greedy_log_det,
            "log_det": self.design.log_det,
            "predicted": self.prediction.to_dict(),
            "predicted_random_plan": self.random_prediction.to_dict(),
            "prior_draws": self.prior_draws,
            "predicted_held_out_rms_under_prior_m": self.prior_held_out_rms,
            "given_postures": self.given,
            "predicted_given_alone": None
            if self.given_prediction is None
            else self.given_prediction.to_dict(),
        }


def postures_csv(joints: Sequence[str], postures: np.ndarray) -> str:
    """The postures as CSV: one header line of joint names, one row per posture [rad or m]."""
    lines = [",".join(joints)]
    lines += [",".join(repr(float(v)) for v in row) for row in np.asarray(postures)]
    return "\n".join(lines) + "\n"


def plan_postures(
    robot: Robot,
    task: Task,
    model: MeasurementJacobian,
    postures: int,
    noise_std: float,
    orientation_noise: float | None = None,
    candidates: int = 2000,
    held_out: int = 200,
    seed: int = 0,
    collision: SelfCollision | None = None,
    criterion: str = "logdet",
    prior: int = 0,
    prior_length: float = 0.005,
    prior_angle: float = 0.005,
    given: np.ndarray | None = None,
) -> PosturePlan:
    """Choose ``postures`` postures among seeded candidates (module docstring).

    ``criterion`` is ``"logdet"`` (D-optimality,
    :func:`~adaptkin.calibration.posture_design.d_optimal_design`) or ``"heldout"``
    (I-optimality: the D-optimal design refined for the predicted held-out error,
    :func:`adaptkin.calibration.posture_i_optimal.i_optimal_design`, with the weight over the
    candidates). ``prior > 0`` (with ``"logdet"``, the full geometric model): the
    pseudo-Bayesian D-optimal design over ``prior`` draws of the true geometry, errors of
    standard deviation ``prior_length`` [m] and ``prior_angle`` [rad] scaled per kind
    (:mod:`adaptkin.calibration.posture_prior`). ``given``: full configurations (K0, nq) of
    postures already measured, which the plan adds to (module docstring).

    Raises:
        InvalidArgument: Bad counts or noise; too few collision-free candidates; an unknown
            criterion; a prior with ``"heldout"`` or with the translation model; negative
            ``prior``; ``given`` not configurations of the robot.
        NotIdentifiable: No such plan determines every identified combination.
    """
    Q_cand = candidate_postures(robot, task, candidates, seed, collision)
    Q_held = held_out_configurations(robot, task, held_out, seed)
    Q_given = np.zeros((0, robot.model.nq)) if given is None else np.asarray(given, dtype=float)
    if Q_given.ndim != 2 or Q_given.shape[1] != robot.model.nq or not np.isfinite(Q_given).all():
        raise InvalidArgument(
            "given", f"need finite configurations (K0, {robot.model.nq}), got {Q_given.shape}"
        )
    C = len(Q_cand)
    A_all = model.jacobians(np.vstack([Q_cand, Q_given]))
    A = A_all[:C]
    columns = structural_columns(A)
    B_all = information_blocks(A_all, columns, noise_std, orientation_noise,
                               model.orientation_rows)  # fmt: skip
    B, B_given = B_all[:C], (B_all[C:] if len(Q_given) else None)
    if int(prior) < 0:
        raise InvalidArgument("prior", f"draws of the prior must be >= 0, got {prior}")
    if prior and criterion != "logdet":
        raise InvalidArgument(
            "criterion", f"the prior's draws average the log det criterion, not {criterion!r}"
        )
    thetas = None
    if prior:
        thetas = prior_draws(model, prior_length, prior_angle, int(prior), seed)
        drawn = prior_blocks(model, thetas, np.vstack([Q_cand, Q_given]), noise_std,
                             orientation_noise)[0]  # fmt: skip
        design = d_optimal_design(
            [b[:C] for b in drawn],
            postures,
            seed=seed,
            given=[b[C:] for b in drawn] if len(Q_given) else None,
        )
    elif criterion == "heldout":
        W = held_out_weight(A, columns, model.orientation_rows)
        design = i_optimal_design(B, W, postures, seed=seed, given=B_given)
    elif criterion == "logdet":
        design = d_optimal_design(B, postures, seed=seed, given=B_given)
    else:
        raise InvalidArgument(
            "criterion", f"must be one of {', '.join(POSTURE_CRITERIA)}, got {criterion!r}"
        )
    Q = Q_cand[design.indices]

    def with_given(Qd: np.ndarray) -> np.ndarray:  # the whole set
        return np.vstack([Q_given, Qd])

    # the design's criterion does not depend on which parameter names a combination (a change
    # of representatives scales det M by a constant); the report names them as the fit would
    reported = fit_representatives(model, A, q=Q_cand)

    def predicted(Qd: np.ndarray) -> AccuracyPrediction:
        return predict_accuracy(model, Qd, noise_std, Q_held, reported, orientation_noise)

    under_prior = None
    if thetas is not None:
        checks = prior_draws(model, prior_length, prior_angle, PREDICTION_DRAWS, seed + 1)
        under_prior = prior_prediction(model, checks, with_given(Q), noise_std, Q_held,
                                       orientation_noise)  # fmt: skip
    alone = None
    if B_given is not None and np.isfinite(log_det(B_given)):
        alone = predicted(Q_given)
    return PosturePlan(
        joints=task.joints,
        postures=np.array([task.active(q) for q in Q]),
        configurations=Q,
        design=design,
        prediction=predicted(with_given(Q)),
        random_prediction=predicted(with_given(Q_cand[:postures])),
        candidates=candidates,
        collision_checked=collision is not None,
        prior_draws=int(prior),
        prior_held_out_rms=under_prior,
        given=len(Q_given),
        given_prediction=alone,
    )


def evaluate_configurations(
    robot: Robot,
    task: Task,
    model: MeasurementJacobian,
    Q: np.ndarray,
    noise_std: float,
    orientation_noise: float | None = None,
    held_out: int = 200,
    seed: int = 0,
) -> AccuracyPrediction:
    """The predicted accuracy of measuring at the full configurations ``Q`` (K, nq): static
    postures, or every measured sample of a trajectory."""
    Q_held = held_out_configurations(robot, task, held_out, seed)
    return predict_accuracy(model, Q, noise_std, Q_held, None, orientation_noise)
