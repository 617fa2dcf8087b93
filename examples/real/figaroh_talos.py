"""FIGAROH's batch calibration of the TALOS contact session, on the same 5 folds as adaptkin's.

The data are those of ``examples/real/talos_contact.py`` (``docs/real-data.md``, section 13):
figaroh-examples' ``examples/talos/data/talos_left_arm_02_10_contact.csv`` (commit c0b5c7f), 61
static postures of TALOS' torso (``torso_1_joint``, ``torso_2_joint``) and left arm
(``arm_left_1_joint`` ... ``arm_left_7_joint``) [rad], each with the position ``x1, y1, z1`` [m]
of a point on the gripper in the frame of a fixed board (the column ``t``, a recording time, is
ignored), and figaroh-examples' ``examples/talos/urdf/talos_full_v2.urdf``. The folds are
:func:`kfold.protocol_folds` (seed 0; 13, 12, 12, 12, 12 postures held out). Each fold's training
rows are fitted by FIGAROH 1.0.2's ``BaseCalibration`` with the cost of figaroh-examples'
``TALOSCalibration`` (``examples/talos/utils/talos_tools.py``) for three model classes, FIGAROH's
names:

======================  ============================================================================
``registration``        the 9 frame parameters (base 6-D, marker point 3-D): level ``full_params``
                        with every joint parameter dropped
``joint_offset``        FIGAROH level ``joint_offset`` (frames + the offsets it keeps)
``full_params``         FIGAROH level ``full_params``: structural QR selection over 6 parameters per
                        joint origin, then the ones the frames absorb dropped, + frames
======================  ============================================================================

The chain runs from ``universe`` (the URDF root) to ``gripper_left_base_link``, FIGAROH's TALOS
tool frame; the base frame (``base_px`` ... ``base_phiz``: the root's pose in the board frame)
and the marker point (``pEEx_1, pEEy_1, pEEz_1`` [m], in ``gripper_left_base_link``) are unknown;
the joints not logged (legs, right arm, head, grippers) stay at FIGAROH's ``q0``, the neutral
configuration. The cost is ``TALOSCalibration.cost_function``: the position residual
``PEE_measured - PEEe`` [m] (x, y, z; no orientation measured), then the ridge rows
``sqrt(c) * var[6:-3]`` [m or rad] on the joint parameters (never on the base or the marker),
``c = --regularization`` (1e-3 as shipped; 0: none). FIGAROH 1.0 rejects a non-zero
``regularization_coefficient`` in a config, so, as in ``TALOSCalibration``, the ridge lives in the
cost alone. The start is ``TALOSCalibration.initialize_variables``': zero, except the base
position at (-0.16, 0.047, 0.16) m (FIGAROH 1.0.2's ``solve`` does not call
``initialize_variables`` and would start at its closed-form frame guess instead: the class here
passes the TALOS start on). ``scipy`` Levenberg-Marquardt, no outlier exclusion (the protocol:
figaroh-examples' driver asks for a 3 m threshold, which drops nothing either). The held-out rows
are predicted with FIGAROH's own forward kinematics at the fitted values (frames carried over)
and scored as adaptkin's are: the RMS and the max over the 61 postures, each held out once, of
the position error norm [mm]. Per fold: the parameters fitted and the training RMS [mm].

With ``--adaptkin-refit``, each fold's ``full_params`` names are mapped to adaptkin's by
``adaptkin_tiago_diagnostics.figaroh_names`` (``d_p<a>_<joint>`` to the parent-frame translation
along the same axis, ``d_phi<a>_<joint>`` to ``<joint>.r<a>``, base and marker to ``base.*``,
``marker.*``, measured frame ``gripper_left_base_link``) and fitted on the same folds by
:func:`adaptkin.calibration.geometric_fit.fit_geometry` (position only, no outlier rejection, no
priors, up to ``REFIT_ITERATIONS`` Gauss-Newton steps: without the ridge the cost is nearly flat
along the directions of the wrist joints, which the session hardly moves, and the parameters walk
to the order of a radian before the steps settle). With ``--regularization 0`` the two fits
minimise the same cost over the same model, so the same figure means the solvers agree; with the
ridge they do not (adaptkin has no ridge here), and the output says so.

Usage::

    python examples/real/figaroh_talos.py URDF talos_left_arm_02_10_contact.csv
        [--models registration,joint_offset,full_params] [--regularization 1e-3]
        [--adaptkin-refit] [--json out.json]
"""

from __future__ import annotations

import argparse
import hashlib
import importlib.metadata
import logging
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pinocchio as pin

sys.path.insert(0, str(Path(__file__).resolve().parent))

from adaptkin_tiago_diagnostics import figaroh_names  # noqa: E402
from figaroh_ur10 import (  # noqa: E402
    add_non_geometric,
    check_non_geometric,
    initialized,
    read_rows,
    solved,
    unified_config,
)
from kfold import pose_errors, protocol_folds, rms, rows, write_json  # noqa: E402
from talos_contact import SHA256, load  # noqa: E402

MODELS = ("registration", "joint_offset", "full_params")
JOINTS = ("torso_1_joint", "torso_2_joint", *(f"arm_left_{i}_joint" for i in range(1, 8)))
FRAME = "gripper_left_base_link"
POINT = ("x1", "y1", "z1")
#: TALOSCalibration.initialize_variables' base position start [m]
BASE_START = (-0.16, 0.047, 0.16)
#: Gauss-Newton steps allowed to the refit: without the ridge FIGAROH's full_params set is nearly
#: flat along the still wrist's directions here and fit_geometry's default 50 stop short of the
#: minimum (the real session's folds take 115 to about 1300)
REFIT_ITERATIONS = 5000


def config(path: Path, level: str, data_file: Path, non_geometric: bool = False) -> Path:
    """TALOS' config: the position of one point on ``gripper_left_base_link`` (figaroh-examples'
    ``talos_config.yaml``, old schema, in the new); ``non_geometric``: FIGAROH's joint
    elasticity too."""
    marker = {"name": "contact", "reference_joint": "arm_left_7_joint",
              "measurable_dof": [True, True, True, False, False, False]}  # fmt: skip
    return unified_config(path, level, data_file, "talos", JOINTS, FRAME, marker, non_geometric)


def calibration_class(regularization: float):
    """figaroh-examples' ``TALOSCalibration``: its cost (ridge coefficient ``regularization``) and
    its start, which FIGAROH 1.0.2's ``solve`` is made to use."""
    from figaroh.calibration import BaseCalibration
    from figaroh.calibration.calibration_tools import calc_updated_fkm, initialize_variables

    class TALOSCalibration(BaseCalibration):
        regularization_coefficient = regularization

        def initialize_variables(self, mode=0, base_position=None):
            var_0, nvars = initialize_variables(self.calib_config, mode=mode)
            names = self.calib_config["param_name"]
            at = [names.index(f"base_p{a}") for a in "xyz"]
            var_0[at] = BASE_START if base_position is None else base_position
            return var_0, nvars

        def solve_optimisation(self, var_init=None, **options):
            if var_init is None:  # BaseCalibration's would be its closed-form frame guess
                var_init, _ = self.initialize_variables()
            return super().solve_optimisation(var_init, **options)

        def cost_function(self, var):
            estimate = calc_updated_fkm(self.model, self.data, var, self.q_measured,
                                        self.calib_config)  # fmt: skip
            residuals = self.PEE_measured - estimate
            if not self.regularization_coefficient:
                return residuals
            frames = set(self._frame_param_names())  # not the base, not the marker
            names = self.calib_config["param_name"]
            joint = var[[k for k, n in enumerate(names) if n not in frames]]
            return np.append(residuals, np.sqrt(self.regularization_coefficient) * joint)

    return TALOSCalibration


def fit(robot_model, model: str, header, rows: np.ndarray, work: Path, regularization: float,
        non_geometric: bool = False):  # fmt: skip
    """FIGAROH fit of one model class on ``rows`` (the session's CSV layout); with
    ``non_geometric``, FIGAROH's joint elasticity too (its ``k_*`` parameters are joint
    parameters of the ridge)."""
    calib = initialized(calibration_class(regularization), robot_model, model, header, rows,
                        work, config, non_geometric)  # fmt: skip
    names, frames = calib.calib_config["param_name"], calib._frame_param_names()
    if not (sum(n.startswith("base_") for n in frames) == 6 and len(frames) == 9
            and all(n in names for n in frames)):  # fmt: skip
        raise RuntimeError(f"not TALOSCalibration's frames (base 6, marker 3): {names}")
    solved(calib)
    if len(calib.outlier_indices):
        raise RuntimeError(f"FIGAROH excluded training postures {calib.outlier_indices}")
    return calib


def figaroh_position_errors(calib, header, table: np.ndarray) -> np.ndarray:
    """Position error norms [mm] of the rows ``table`` (the session's layout), FIGAROH's model
    at its fitted values."""
    from figaroh.calibration.calibration_tools import calc_updated_fkm

    cfg = dict(calib.calib_config, NbSample=len(table))
    q = np.tile(np.asarray(cfg["q0"], dtype=float), (len(table), 1))
    q[:, cfg["config_idx"]] = table[:, [header.index(j) for j in JOINTS]]
    predicted = calc_updated_fkm(calib.model, calib.data, calib.LM_result.x, q, cfg)
    predicted = np.asarray(predicted).reshape(3, -1).T
    measured = table[:, [header.index(c) for c in POINT]]
    return np.linalg.norm(predicted - measured, axis=1) * 1e3


def adaptkin_refit(args, names_by_fold) -> dict:
    """FIGAROH's per-fold sets fitted by adaptkin's ``fit_geometry`` (module docstring)."""
    from adaptkin.calibration.geometric_fit import FitSettings, fit_geometry
    from adaptkin.calibration.geometric_identification import log_arrays
    from adaptkin.io.mocap import read_static_postures
    from adaptkin.model.geometric_model import GeometricModel
    from adaptkin.model.geometry_parameters import preset_names

    robot = load(args.urdf)
    log = read_static_postures(args.data, joints=JOINTS)
    full = GeometricModel(robot, FRAME, preset_names(robot, FRAME, "full", True, True))
    settings = FitSettings(outlier_threshold=None, max_iterations=REFIT_ITERATIONS)
    position, folds = [], []
    for held, names in zip(protocol_folds(len(log)), names_by_fold, strict=True):
        train = np.setdiff1d(np.arange(len(log)), held)
        geometry = GeometricModel(robot, FRAME, figaroh_names(full, names, ["base.*", "marker.*"]))
        fit = fit_geometry(geometry, *log_arrays(robot, rows(log, train)), settings=settings)
        p, _ = pose_errors(robot, geometry, fit.theta, rows(log, held))
        position += list(p)
        folds.append({"parameters": geometry.size, "fitted": len(fit.fitted),
                      "held_out_position_rms_mm": rms(p), "train_position_rms_mm": fit.rms * 1e3,
                      "iterations": fit.iterations, "converged": fit.converged})  # fmt: skip
    p = np.array(position)
    return {"position_rms_mm": rms(p), "position_max_mm": float(p.max()), "folds": folds}


def main(argv: list[str] | None = None) -> list[dict]:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("urdf", type=Path)
    parser.add_argument(
        "data", type=Path, help="figaroh-examples' talos_left_arm_02_10_contact.csv"
    )
    parser.add_argument("--models", default=",".join(MODELS))
    parser.add_argument(
        "--regularization", type=float, default=1e-3,
        help="TALOSCalibration's ridge coefficient on the joint parameters (0: none)",
    )  # fmt: skip
    parser.add_argument(
        "--adaptkin-refit", action="store_true", help="also fit FIGAROH's sets with adaptkin"
    )
    add_non_geometric(parser)
    parser.add_argument("--json", type=Path)
    args = parser.parse_args(argv)
    models = [m.strip() for m in args.models.split(",") if m.strip()]
    if unknown := [m for m in models if m not in MODELS]:
        parser.error(f"unknown models {unknown}; valid: {', '.join(MODELS)}")
    if args.regularization < 0:
        parser.error("--regularization must be >= 0")
    check_non_geometric(parser, args)

    logging.getLogger("figaroh").setLevel(logging.ERROR)
    logging.getLogger("calibration").setLevel(logging.ERROR)
    robot_model = pin.buildModelFromUrdf(str(args.urdf))  # kinematics only, no mimic joints
    header, table = read_rows(args.data)
    digest = hashlib.sha256(args.data.read_bytes()).hexdigest()
    check = "as published" if digest == SHA256 else f"{digest}, NOT the published file"
    ridge = (f"ridge sqrt({args.regularization:g}) * joint parameters" if args.regularization
             else "no ridge")  # fmt: skip
    print(f"FIGAROH {importlib.metadata.version('figaroh')}, Pinocchio {pin.__version__}; "
          f"{args.data.name}: {len(table)} postures, sha256 {check}; TALOSCalibration's cost, "
          f"{ridge}; 5-fold within one session, every posture held out once; pooled RMS (max) "
          "of the position error [mm]")  # fmt: skip
    results = []
    with tempfile.TemporaryDirectory() as tmp:
        for model in models:
            start = time.perf_counter()
            position, names, folds = [], [], []
            for held in protocol_folds(len(table)):
                train = np.setdiff1d(np.arange(len(table)), held)
                calib = fit(robot_model, model, header, table[train], Path(tmp),
                            args.regularization, args.non_geometric)  # fmt: skip
                cfg = calib.calib_config
                names.append(list(cfg["param_name"]))
                errors = figaroh_position_errors(calib, header, table[held])
                position += list(errors)
                folds.append({
                    "held_out_rows": held.tolist(), "parameters": len(calib.LM_result.x),
                    "held_out_position_rms_mm": rms(errors),
                    "train_position_rms_mm": rms(figaroh_position_errors(calib, header,
                                                                         table[train])),
                    "absorbed": list(cfg.get("absorbed_param_name", [])),
                    "solver_success": bool(calib.LM_result.success),
                    "function_evaluations": int(calib.LM_result.nfev),
                    "values": dict(zip(cfg["param_name"], calib.LM_result.x.tolist(),
                                       strict=True)),
                })  # fmt: skip
            p = np.array(position)
            result = {"model": model, "regularization": args.regularization,
                      "position_rms_mm": rms(p), "position_max_mm": float(p.max()),
                      "seconds": time.perf_counter() - start, "folds": folds}  # fmt: skip
            train = [f["train_position_rms_mm"] for f in folds]
            failed = sum(not f["solver_success"] for f in folds)
            print(f"  {model:12s}: {result['position_rms_mm']:.3f} "
                  f"({result['position_max_mm']:.2f}) mm | parameters per fold "
                  f"{[f['parameters'] for f in folds]}, train {min(train):.3f}-{max(train):.3f} "
                  f"mm, {result['seconds']:.1f} s"
                  + (f"; SOLVER FAILED on {failed} fold(s)" if failed else ""),
                  flush=True)  # fmt: skip
            if model == "full_params" and args.adaptkin_refit:
                refit = result["adaptkin_refit"] = adaptkin_refit(args, names)
                rf = [f["train_position_rms_mm"] for f in refit["folds"]]
                relative = refit["position_rms_mm"] / result["position_rms_mm"] - 1
                steps = [f["iterations"] for f in refit["folds"]]
                figure = (
                    f"{refit['position_rms_mm']:.3f} ({refit['position_max_mm']:.2f}) mm, "
                    f"train {min(rf):.3f}-{max(rf):.3f} mm, {min(steps)}-{max(steps)} "
                    "Gauss-Newton steps"
                    + (
                        ""
                        if all(f["converged"] for f in refit["folds"])
                        else " (STOPPED AT THE CAP)"
                    )
                )
                if args.regularization:
                    print(
                        f"  {'':12s}  the same sets fitted by adaptkin's fit_geometry WITHOUT "
                        f"the ridge (not a check of agreement: adaptkin has no ridge here; "
                        f"--regularization 0 is): {figure}, {relative:+.2%} from FIGAROH's"
                    )
                else:
                    print(
                        f"  {'':12s}  the same sets fitted by adaptkin's fit_geometry (the "
                        f"same cost): {figure}, relative difference {relative:+.1e}"
                    )
            results.append(result)
    write_json(args.json, results)
    return results


if __name__ == "__main__":
    main()
