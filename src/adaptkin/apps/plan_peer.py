r"""adaptkin's posture design beside FIGAROH's posture selection, on the same arm, model and
candidates (``adaptkin plan --postures N --peer``, ``examples/plan_vs_figaroh.py``).

Designs of ``N`` postures among the same seeded candidates
(:func:`adaptkin.calibration.posture_design.candidate_postures`):

* ``adaptkin``: greedy start and Fedorov exchange on ``log det`` of the information of the
  identified combinations (:func:`adaptkin.calibration.posture_design.d_optimal_design`);
* ``adaptkin-prior`` (full geometric model): the pseudo-Bayesian D-optimal design, the mean
  ``log det`` over ``prior`` seeded draws of the true geometry from the simulation's own
  perturbation law (:mod:`adaptkin.calibration.posture_prior`; draws seeded apart from the
  simulated true arms; ``plan --prior K``);
* ``adaptkin-heldout``: the D-optimal design and seeded random ones refined by Fedorov's exchange on
  the predicted held-out error ``tr(W M^-1)``, ``W`` over the candidates (I-optimality,
  :func:`adaptkin.calibration.posture_i_optimal.i_optimal_design`; ``plan --criterion
  heldout``);
* ``figaroh-socp``: FIGAROH 1.0.2 as its users run it: ``BaseOptimalCalibration`` on the
  candidates (its own regressor, ``calibration_level: full_params``, base known, tool frame
  unknown, a position marker), the SOCP relaxation ``max det(sum w_i X_i)^(1/n)``,
  ``sum w_i <= 1`` (picos + cvxopt), then the ``N`` largest weights (its ranking; its default
  threshold rule keeps every weight above 1e-5, which here is every candidate);
* ``figaroh-socp-same``: FIGAROH's ``SOCPOptimizer`` fed adaptkin's per-posture information
  matrices ``B_k^T B_k`` (the same model), the ``N`` largest weights;
* ``figaroh-detmax``: FIGAROH's ``Detmax`` exchange on the same matrices, seeded (its
  ``main_algo`` keeps the chosen set in a local variable; the set is read from its last
  criterion evaluation, which is of the final set);
* ``random``: the first ``N`` candidates.

Each design is scored the same way: the predicted held-out error
(:func:`adaptkin.calibration.information.predict_accuracy`, adaptkin's model) and the
*measured* one in simulation: ``seeds`` true arms (translation model: every chain origin
translation perturbed by 5 mm, :func:`adaptkin.arms.setup.perturbed_robot`; full model:
:func:`adaptkin.arms.geometric_setup.perturbation`, 5 mm / 5 mrad), Gaussian noise at the
design's postures, the batch fit (linear least squares on the base parameters; for the full
model :func:`adaptkin.calibration.geometric_fit.fit_geometry`, no priors, no rejection), and
the RMS over the held-out configurations of the distance to the true arm's point; the figure is
the root mean square over seeds (its expectation is what is predicted;
:mod:`adaptkin.apps.plan_measured`). Seeds are paired across designs: seed ``s`` is the same
true arm for every design, and the same noise at the same candidate (the noise of every
candidate is drawn, each design measures its own); the mean and standard error over seeds of
the per-seed difference ``e_s(design) - e_s(figaroh-detmax)`` are printed. For the full model the
predicted held-out error is given twice: at the nominal model (what the designs were built on)
and under the prior, over 32 draws of the simulation's perturbation law other than the
design's and the simulated arms' (:func:`adaptkin.calibration.posture_prior.prior_prediction`).
"""

from __future__ import annotations

import contextlib
import io
import logging
import random
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from adaptkin.apps.plan_measured import PERTURB, measured_held_out, paired_difference
from adaptkin.calibration.information import (
    GeometricJacobian,
    information_blocks,
    predict_accuracy,
    structural_columns,
)
from adaptkin.calibration.posture_design import candidate_postures, d_optimal_design
from adaptkin.calibration.posture_i_optimal import held_out_weight, i_optimal_design
from adaptkin.calibration.posture_plan import (
    PREDICTION_DRAWS,
    held_out_configurations,
    measurement_model,
)
from adaptkin.calibration.posture_prior import prior_blocks, prior_draws, prior_prediction
from adaptkin.exceptions import MissingExtra
from adaptkin.model.robot import Robot
from adaptkin.model.task import Task

#: The design the paired differences are taken against.
REFERENCE = "figaroh-detmax"


def _figaroh() -> Any:
    try:
        from figaroh.optimal import base_optimal_calibration
    except ImportError as error:  # pragma: no cover - depends on the environment
        raise MissingExtra("The FIGAROH comparison", "bench", "figaroh") from error
    return base_optimal_calibration


def figaroh_socp_ranking(robot: Robot, task: Task, Q: np.ndarray) -> tuple[list[int], float]:
    """FIGAROH's own selection on candidates ``Q`` (module docstring); ``(ranking, seconds)``."""
    import yaml

    boc = _figaroh()
    model = robot.model.copy()
    joints = [model.names[j] for j in range(1, model.njoints)]
    marker_joint = model.names[int(model.frames[robot.frame_id(task.frame)].parentJoint)]

    class Optimal(boc.BaseOptimalCalibration):  # type: ignore[misc,name-defined]
        def load_param(self, config_file: str, setting_type: str = "calibration") -> None:
            super().load_param(config_file, setting_type)
            self.calib_config.setdefault("known_baseframe", True)
            self.calib_config.setdefault("known_tipframe", False)

    with tempfile.TemporaryDirectory() as folder:
        candidates = Path(folder) / "candidates.yaml"
        candidates.write_text(
            yaml.safe_dump(
                {"calibration_joint_names": joints,
                 "calibration_joint_configurations": np.asarray(Q).tolist()}
            )
        )  # fmt: skip
        calibration = {
            "enabled": True,
            "type": "kinematic_calibration",
            "parameters": {"calibration_level": "full_params", "include_non_geometric": False},
            "kinematics": {"base_frame": "universe", "tool_frame": task.frame},
            "measurements": {
                "markers": [
                    {
                        "reference_joint": marker_joint,
                        "measurable_dof": [True, True, True, False, False, False],
                    }
                ],
                "poses": {"base_pose": None, "tool_pose": None},
            },  # fmt: skip
            "data": {"sample_configurations_file": str(candidates), "number_of_samples": len(Q)},
        }
        config = Path(folder) / "config.yaml"
        config.write_text(
            yaml.safe_dump({"robot": {"name": robot.name or "robot"},
                            "tasks": {"calibration": calibration}})
        )  # fmt: skip
        wrapper = pin.RobotWrapper(model, pin.GeometryModel(), pin.GeometryModel())
        wrapper.q0 = pin.neutral(model)
        logging.disable(logging.WARNING)
        try:
            start = time.perf_counter()
            with contextlib.redirect_stdout(io.StringIO()):
                optimal = Optimal(wrapper, str(config))
                optimal.initialize()
                _, weights = boc.SOCPOptimizer(optimal._subX_dict, optimal.calib_config).solve()
            seconds = time.perf_counter() - start
        finally:
            logging.disable(logging.NOTSET)
    return [int(k) for k in weights], seconds


def _pool(B: np.ndarray) -> dict[int, np.ndarray]:
    """FIGAROH's candidate pool ``{k: X_k}``, ``X_k = D^-1/2 B_k^T B_k D^-1/2`` with ``D`` the
    diagonal of the candidates' mean information: a change of units of the combinations, which
    leaves every determinant ratio, hence the D-optimal choice, unchanged (cvxopt fails on the
    raw whitened matrices, entries ~1e8 in mixed units)."""
    X = np.einsum("kmi,kmj->kij", B, B)
    d = np.sqrt(np.diag(X.mean(axis=0)))
    X = X / np.outer(d, d)[None]
    return {k: X[k] for k in range(len(B))}


def figaroh_socp_same(B: np.ndarray) -> tuple[list[int], float]:
    """FIGAROH's ``SOCPOptimizer`` on adaptkin's information blocks; ``(ranking, seconds)``."""
    boc = _figaroh()
    pool = _pool(B)
    start = time.perf_counter()
    with contextlib.redirect_stdout(io.StringIO()):
        _, weights = boc.SOCPOptimizer(pool, {"NbSample": len(B)}).solve()
    return [int(k) for k in weights], time.perf_counter() - start


class _Stop(Exception):
    """Raised to end a ``Detmax`` run that does not converge."""


def figaroh_detmax(
    B: np.ndarray, N: int, seed: int, max_loops: int = 100
) -> tuple[list[int], float, bool]:
    """FIGAROH's ``Detmax`` on adaptkin's information blocks; ``(chosen, seconds,
    converged)``.

    ``Detmax.main_algo`` loops until the posture it adds is the one it removes, with no test
    of improvement, so it can cycle; it is stopped after ``max_loops`` add-remove loops and the
    last set of ``N`` it evaluated (the set at the end of a loop) is returned.
    """
    boc = _figaroh()
    limit = max_loops * (len(B) + N + 2)

    class Recorded(boc.Detmax):  # type: ignore[misc,name-defined]
        last: list[int] = []
        calls = 0

        def get_critD(self, chosen: list[int]) -> float:  # noqa: N802 - FIGAROH's name
            self.calls += 1
            if len(chosen) == N:
                self.last = [int(k) for k in chosen]
            if self.calls > limit:
                raise _Stop
            return float(super().get_critD(chosen))

    random.seed(seed)  # Detmax draws its start with the random module
    optimiser = Recorded(_pool(B), N)
    start = time.perf_counter()
    converged = True
    try:
        optimiser.main_algo()
    except _Stop:
        converged = False
    return optimiser.last, time.perf_counter() - start, converged


def compare_with_figaroh(
    robot: Robot,
    task: Task,
    model: str,
    base: bool,
    marker: bool,
    postures: int,
    noise_std: float,
    candidates: int = 500,
    held_out: int = 200,
    seed: int = 0,
    seeds: int = 10,
    prior: int = 8,
    only: Sequence[str] | None = None,
) -> list[dict[str, Any]]:
    """One row per design (module docstring): its method, predicted and measured held-out
    error [mm], the paired difference of the measured error to ``figaroh-detmax``'s (mean and
    standard error over seeds [mm]), and the selection's time [s]. ``prior``: draws of the
    ``adaptkin-prior`` design (0: no such row; only with the full geometric model). ``only``:
    score just these designs (and ``figaroh-detmax``, the reference; the others' rows are
    left out): each row's figures do not depend on which others are scored."""
    measurement = measurement_model(robot, task, model, base, marker)
    geometric = isinstance(measurement, GeometricJacobian)
    Q_cand = candidate_postures(robot, task, candidates, seed)
    Q_held = held_out_configurations(robot, task, held_out, seed)
    A = measurement.jacobians(Q_cand)
    columns = structural_columns(A)
    B = information_blocks(A, columns, noise_std)
    start = time.perf_counter()
    ours = d_optimal_design(B, postures, seed=seed).indices.tolist()
    designs = {"adaptkin": (ours, time.perf_counter() - start, True)}
    if geometric and prior:
        start = time.perf_counter()
        thetas = prior_draws(measurement, *PERTURB, prior, seed)
        blocks = prior_blocks(measurement, thetas, Q_cand, noise_std)[0]
        chosen = d_optimal_design(blocks, postures, seed=seed).indices.tolist()
        designs["adaptkin-prior"] = (chosen, time.perf_counter() - start, True)
    W = held_out_weight(A, columns, measurement.orientation_rows)
    start = time.perf_counter()
    i_optimal = i_optimal_design(B, W, postures, seed=seed).indices.tolist()
    designs["adaptkin-heldout"] = (i_optimal, time.perf_counter() - start, True)
    failed: dict[str, str] = {}
    for method, select in (
        ("figaroh-socp", lambda: figaroh_socp_ranking(robot, task, Q_cand)),
        ("figaroh-socp-same", lambda: figaroh_socp_same(B)),
    ):
        try:
            ranking, seconds = select()
            designs[method] = (ranking[:postures], seconds, True)
        except (ValueError, ArithmeticError) as error:  # cvxopt's numerical failures
            failed[method] = f"{type(error).__name__}: {error}"
    designs[REFERENCE] = figaroh_detmax(B, postures, seed)
    designs["random"] = (list(range(postures)), 0.0, True)
    checks = prior_draws(measurement, *PERTURB, PREDICTION_DRAWS, seed + 1) if geometric else None
    rows: list[dict[str, Any]] = [
        {"method": m, "failed": why} for m, why in failed.items() if only is None or m in only
    ]
    errors: dict[str, np.ndarray] = {}
    for method, (chosen, seconds, converged) in designs.items():
        if only is not None and method not in only and method != REFERENCE:
            continue
        index = np.array(chosen, dtype=int)
        Q = Q_cand[index]
        prediction = predict_accuracy(measurement, Q, noise_std, Q_held, columns)
        errors[method] = measured_held_out(
            robot, task, measurement, Q, Q_held, noise_std, seeds, index, len(Q_cand)
        )
        under_prior = (
            None if checks is None
            else prior_prediction(measurement, checks, Q, noise_std, Q_held) * 1e3
        )  # fmt: skip
        rows.append(
            {
                "method": method,
                "postures": len(chosen),
                "distinct": len(set(chosen)),
                "log_det": prediction.log_det,
                "predicted_mm": prediction.held_out_rms * 1e3,
                "predicted_prior_mm": under_prior,
                "measured_mm": float(np.sqrt(np.mean(errors[method] ** 2))) * 1e3,
                "measured_max_mm": float(errors[method].max()) * 1e3,
                "seconds": seconds,
                "converged": converged,
                "seeds": seeds,
            }
        )
    for row in rows:
        if "failed" not in row:
            row.update(paired_difference(errors[row["method"]], errors[REFERENCE]))
    return rows


def comparison_lines(rows: list[dict[str, Any]]) -> list[str]:
    """The rows as a markdown table."""
    lines = [
        "| design | postures | log det M | predicted held-out [mm] | predicted under the prior "
        f"[mm] | measured [mm] (RMS over seeds) | minus {REFERENCE} [mm] (mean +- s.e.) | "
        "selection [s] |",
        "|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        if "failed" in r:
            lines.append(f"| {r['method']} | failed ({r['failed']}) | | | | | | |")
            continue
        prior = "" if r["predicted_prior_mm"] is None else f"{r['predicted_prior_mm']:.4f}"
        paired = (
            "" if r["method"] == REFERENCE
            else f"{r['paired_mm']:+.4f} +- {r['paired_se_mm']:.4f}"
        )  # fmt: skip
        lines.append(
            f"| {r['method']} | {r['postures']} ({r['distinct']} distinct) | {r['log_det']:.2f} "
            f"| {r['predicted_mm']:.4f} | {prior} | {r['measured_mm']:.4f} | {paired} "
            f"| {r['seconds']:.2f}" + ("" if r["converged"] else " (stopped: cycling)") + " |"
        )
    return lines
