r"""The peer: FIGAROH's batch geometric calibration on static postures, beside adaptkin's.

FIGAROH (PyPI ``figaroh``, ``pip install 'adaptkin[bench]'``) calibrates offline from a set of
static postures: Pinocchio's kinematic regressor, QR base parameters, scipy Levenberg-Marquardt.
Here, for the UR5 case ``ur5_pose6`` of :mod:`adaptkin.arms.cases` (the true arm of
:func:`adaptkin.arms.setup.arm_experiment`, 5 mm per parameter, seeded):

1. ``postures`` seeded random configurations of the six joints within their limits, the true
   ``tool0`` position at each plus Gaussian noise (``noise_std`` per axis);
2. FIGAROH: a unified YAML config and a CSV (``x1, y1, z1`` and one column per joint) written to a
   temporary folder, ``BaseCalibration`` with the position residual as cost, ``initialize()`` and
   ``solve()``; its model is scored with ``calc_updated_fkm``;
3. adaptkin's batch least squares (:func:`adaptkin.apps.accuracy.position_fit`, solved by
   :func:`adaptkin.calibration.batch.subspace_fit`) on the same postures;
4. both scored on the held-out configurations of :mod:`adaptkin.apps.accuracy`.

FIGAROH's ``full_params`` model has six parameters per joint (translations and rotations) and an
unknown tool frame, more than adaptkin's translation-only selection; both models contain the
truth (only translations were perturbed). FIGAROH 1.0.2 leaves ``known_baseframe`` and
``known_tipframe`` unset when it converts a unified config; they are set here (base known, tool
unknown).
"""

from __future__ import annotations

import contextlib
import io
import logging
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from adaptkin.apps.accuracy import held_out, position_fit
from adaptkin.arms.cases import arm_setup
from adaptkin.arms.setup import ArmSetup
from adaptkin.calibration.identifiability import random_configurations
from adaptkin.calibration.validation import HELD_OUT_SEED
from adaptkin.exceptions import MissingExtra

#: Seed offset of the static postures (distinct from the run's and the held-out set's).
POSTURE_SEED = 4241


def _import_figaroh() -> Any:
    require_peer()
    from figaroh.calibration import base_calibration, calibration_tools

    return base_calibration, calibration_tools


def require_peer() -> None:
    """Check, before any run, that the FIGAROH comparison can run: figaroh, pandas and yaml
    import (the ``bench`` extra).

    Raises:
        MissingExtra: One of them is missing (names the pip command).
    """
    try:
        import pandas  # noqa: F401
        import yaml  # noqa: F401
        from figaroh.calibration import base_calibration, calibration_tools  # noqa: F401
    except ImportError as error:  # depends on the environment
        raise MissingExtra(
            f"The FIGAROH comparison ({error.name or 'figaroh'} missing)", "bench", "figaroh"
        ) from error


def static_measurements(
    setup: ArmSetup, postures: int, noise_std: float, seed: int
) -> tuple[np.ndarray, np.ndarray]:
    """Configurations (P, nq) and noisy true frame positions (P, 3) [m] at static postures."""
    model = setup.true_robot.model
    data = model.createData()
    frame = setup.true_robot.frame_id(setup.task.frame)
    Q = random_configurations(setup.nominal, setup.task, postures, seed + POSTURE_SEED)
    rng = np.random.default_rng(seed + POSTURE_SEED)
    X = np.empty((postures, 3))
    for k, q in enumerate(Q):
        pin.forwardKinematics(model, data, q)
        X[k] = pin.updateFramePlacement(model, data, frame).translation
    return Q, X + rng.normal(0.0, noise_std, X.shape)


def adaptkin_batch(setup: ArmSetup, Q: np.ndarray, X: np.ndarray) -> tuple[np.ndarray, float]:
    """adaptkin's batch least squares (:func:`adaptkin.apps.accuracy.position_fit`) on static
    postures; ``(beta, seconds)``."""
    start = time.perf_counter()
    beta = position_fit(setup, Q, X)
    return beta, time.perf_counter() - start


def figaroh_calibration(setup: ArmSetup, Q: np.ndarray, X: np.ndarray) -> tuple[Any, float]:
    """Run FIGAROH on the postures; ``(predict, seconds)`` with ``predict(Q) -> (K, 3)`` [m]."""
    base_calibration, calibration_tools = _import_figaroh()
    import pandas as pd
    import yaml

    model = setup.nominal.model.copy()
    joints = [model.names[j] for j in range(1, model.njoints)]
    frame = setup.task.frame
    marker_joint = model.names[int(model.frames[setup.nominal.frame_id(frame)].parentJoint)]

    class Calibration(base_calibration.BaseCalibration):  # type: ignore[misc,name-defined]
        def load_param(self, config_file: str, setting_type: str = "calibration") -> None:
            super().load_param(config_file, setting_type)
            self.calib_config.setdefault("known_baseframe", True)
            self.calib_config.setdefault("known_tipframe", False)

        def cost_function(self, var: np.ndarray) -> np.ndarray:
            predicted = calibration_tools.calc_updated_fkm(
                self.model, self.data, var, self.q_measured, self.calib_config
            )
            return self.PEE_measured - predicted

    with tempfile.TemporaryDirectory() as folder:
        data_file = Path(folder) / "data.csv"
        columns = {f"{a}1": X[:, i] for i, a in enumerate("xyz")}
        columns.update({j: Q[:, model.joints[model.getJointId(j)].idx_q] for j in joints})
        pd.DataFrame(columns).to_csv(data_file, index=False)
        config = {
            "robot": {"name": setup.nominal.name or "robot"},
            "tasks": {
                "calibration": {
                    "enabled": True,
                    "type": "kinematic_calibration",
                    "parameters": {
                        "calibration_level": "full_params",
                        "include_non_geometric": False,
                        "regularization_coefficient": 0.0,
                        "outlier_threshold": 0.05,
                    },
                    "kinematics": {"base_frame": "universe", "tool_frame": frame},
                    "measurements": {
                        "markers": [
                            {
                                "reference_joint": marker_joint,
                                "measurable_dof": [True, True, True, False, False, False],
                            }
                        ],
                        "poses": {"base_pose": None, "tool_pose": None},
                    },
                    "data": {"source_file": str(data_file), "number_of_samples": len(Q)},
                }
            },
        }
        config_file = Path(folder) / "config.yaml"
        config_file.write_text(yaml.safe_dump(config))
        robot = pin.RobotWrapper(model, pin.GeometryModel(), pin.GeometryModel())
        robot.q0 = pin.neutral(model)
        quiet = io.StringIO()
        logging.disable(logging.WARNING)
        try:
            start = time.perf_counter()
            with contextlib.redirect_stdout(quiet):
                calibration = Calibration(robot, str(config_file))
                calibration.initialize()
                calibration.solve(enable_logging=False, plotting=False, save_results=False)
            seconds = time.perf_counter() - start
        finally:
            logging.disable(logging.NOTSET)
    var = np.array(calibration.var_)
    config_dict = dict(calibration.calib_config)

    def predict(Q_eval: np.ndarray) -> np.ndarray:
        config_eval = dict(config_dict, NbSample=len(Q_eval))
        flat = calibration_tools.calc_updated_fkm(
            calibration.model, calibration.data, var, Q_eval, config_eval
        )
        return np.asarray(flat).reshape(3, len(Q_eval)).T  # FIGAROH stacks x..., y..., z...

    return predict, seconds


def peer_run(noise_std: float, seed: int, postures: int = 60) -> dict[str, Any]:
    """FIGAROH and adaptkin's batch on the same static postures of the UR5 case."""
    setup = arm_setup("ur5_pose6", duration=1.0, seed=seed)
    Q, X = static_measurements(setup, postures, noise_std, seed)
    scorer = held_out(setup, seed=seed)
    beta, adaptkin_seconds = adaptkin_batch(setup, Q, X)
    predict, figaroh_seconds = figaroh_calibration(setup, Q, X)
    # the held-out set of adaptkin.apps.accuracy.held_out, re-drawn with its seed for FIGAROH's
    # model
    Q_held = random_configurations(
        setup.nominal, setup.task, scorer.x_true.shape[0], seed + HELD_OUT_SEED
    )
    figaroh_error = predict(Q_held) - scorer.x_true
    return {
        "case": "ur5_pose6",
        "postures": postures,
        "noise_mm": noise_std * 1e3,
        "seed": seed,
        "heldout_rms_adaptkin_batch_mm": float(scorer.rms(beta)) * 1e3,
        "heldout_rms_figaroh_mm": float(np.sqrt((figaroh_error**2).sum(axis=1).mean())) * 1e3,
        "heldout_rms_nominal_mm": float(scorer.rms(setup.parameters.nominal)) * 1e3,
        "adaptkin_batch_s": adaptkin_seconds,
        "figaroh_s": figaroh_seconds,
    }


def peer_study(
    noise_levels: tuple[float, ...] = (0.05e-3, 0.1e-3, 0.5e-3),
    seeds: tuple[int, ...] = (0, 1, 2),
    postures: int = 60,
    progress: Callable[[str], None] | None = None,
) -> list[dict[str, Any]]:
    """Every (noise, seed) run of :func:`peer_run`; ``progress`` is told each run's name before
    it starts."""
    require_peer()
    rows = []
    for noise in noise_levels:
        for seed in seeds:
            if progress is not None:
                progress(f"FIGAROH comparison: noise {noise * 1e3:.2f} mm, seed {seed}")
            rows.append(peer_run(noise, seed, postures))
    return rows
