"""FIGAROH's batch calibration of the TIAGo on real motion-capture postures, judged held out.

Fits FIGAROH's ``BaseCalibration`` on one static-posture session (``SESSION_TRAIN``) and prints
the position error of marker point 1 on other sessions (``SESSION_TEST``...), for five model
classes:

==========================  =======================================================================
model                       parameters (FIGAROH names)
==========================  =======================================================================
``registration``            nominal joints; base frame (``base_px`` ... ``base_phiz``) and marker
                            offset (``pEEx_1, pEEy_1, pEEz_1``) only: level ``joint_offset`` with
                            every joint parameter dropped
``joint_offset``            FIGAROH level ``joint_offset``: + one zero offset per joint
                            (``offsetRZ_arm_k_joint``, ``offsetPZ_torso_lift_joint``)
``translations``            level ``full_params`` restricted to the joint-origin translations
                            (``d_px/d_py/d_pz_<joint>``), + base + marker
``translations+offsets``    + the rotation about each revolute joint's own axis (``d_phiz_<joint>``:
                            its zero offset)
``full_params``             FIGAROH level ``full_params``: 6 per joint origin (structural QR
                            selection), + base + marker
==========================  =======================================================================

For every class FIGAROH drops the parameters the base and marker frames absorb on the training
postures (``BaseCalibration.eliminate_absorbed_parameters``: torso and arm_1 offsets, ...); the
printed parameter count is what was fitted. Base and marker frames are estimated (unknown),
started at FIGAROH's closed-form guess; the cost is FIGAROH's SE(3) log-map position residual,
unweighted (as figaroh-examples' ``TiagoCalibration``). Nothing is fitted on a test session.

The sessions are read by :func:`adaptkin.io.mocap.read_static_postures` (the same reader the
adaptkin fits use) and handed to FIGAROH as a CSV in its own layout (``x1,y1,z1,<joints>``).
Where the data comes from: ``docs/real-data.md``.

Usage (from the repository root; the data directory holds figaroh-examples' posture files)::

    D=path/to/figaroh-examples/examples/tiago/data/calibration/mocap
    python examples/real/figaroh_tiago.py $D/qualisys_2021-11-30_static_postures.csv \\
        $D/qualisys_2021-11-26_static_postures.csv \\
        $D/qualisys_2021-11-30-1403_static_postures.csv \\
        $D/qualisys_2021-11-30-1504_static_postures.csv

Options: ``--urdf`` (default: example-robot-data's ``tiago.urdf``; figaroh-examples uses
``tiago_48_schunk.urdf``, the same arm geometry up to the torso and arm_1 placements, which the
base absorbs), ``--models``, ``--point``, ``--outlier-threshold`` (FIGAROH's sample exclusion, off
by default: no posture is dropped), ``--json``, ``--base-body b`` (the point in the frame of the
base body whose pose columns are ``xb, ..., phizb``: the Vicon and OptiTrack sessions),
``--non-geometric`` (FIGAROH's ``include_non_geometric``: one joint-elasticity parameter per
active joint, ``k_<axis>_<joint>``, a deflection proportional to the joint's gravity torque; it
enters the ``joint_offset`` and ``full_params`` classes, the translation classes keep their own
parameter lists).
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import importlib.metadata
import io
import json
import logging
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

from adaptkin.io.logs import MeasurementLog
from adaptkin.io.mocap import read_static_postures

MODELS = ("registration", "joint_offset", "translations", "translations+offsets", "full_params")
TOOL_FRAME = "wrist_ft_tool_link"
JOINTS = ("torso_lift_joint", *(f"arm_{k}_joint" for k in range(1, 8)))


def default_urdf() -> Path:
    """example-robot-data's TIAGo (installed with adaptkin; no meshes needed)."""
    share = importlib.metadata.distribution("example-robot-data").locate_file(
        "cmeel.prefix/share/example-robot-data/robots"
    )
    return Path(str(share)) / "tiago_description" / "robots" / "tiago.urdf"


def figaroh_csv(log: MeasurementLog, path: Path) -> Path:
    """The log in FIGAROH's calibration CSV layout: ``x1,y1,z1`` then the joint columns."""
    with open(path, "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["x1", "y1", "z1", *log.joints])
        for k in range(len(log)):
            writer.writerow([repr(float(v)) for v in (*log.x[k], *log.q[k])])
    return path


def figaroh_config(path: Path, level: str, data_file: Path, joints, outlier, tool_frame,
                   non_geometric: bool = False) -> Path:  # fmt: skip
    """A FIGAROH 1.x unified config (schema 2.0) for one calibration run."""
    import yaml

    config = {
        "_metadata": {"schema_version": "2.0", "config_type": "robot_configuration"},
        "robot": {"name": "tiago", "properties": {"joints": {"active_joints": list(joints)}}},
        "tasks": {
            "calibration": {
                "enabled": True,
                "parameters": {
                    "calibration_level": level,
                    "include_non_geometric": non_geometric,
                    "outlier_threshold": outlier,
                },
                "kinematics": {"base_frame": "universe", "tool_frame": tool_frame},
                "measurements": {
                    "markers": [
                        {
                            "name": "hand_point",
                            "reference_joint": joints[-1],
                            "measurable_dof": [True, True, True, False, False, False],
                        }
                    ],
                    "poses": {"base_pose": [0.0] * 6, "tool_pose": [0.0] * 6},
                },
                "data": {"source_file": str(data_file), "validation_data_file": ""},
            }
        },
    }
    path.write_text(yaml.safe_dump(config, sort_keys=False))
    return path


def calibration_class():
    """BaseCalibration with figaroh-examples' TIAGo cost: unweighted SE(3) log-map residuals."""
    from figaroh.calibration import BaseCalibration
    from figaroh.calibration.calibration_tools import calc_updated_fkm

    class TiagoMocapCalibration(BaseCalibration):
        def cost_function(self, var):
            estimate = calc_updated_fkm(
                self.model, self.data, var, self.q_measured, self.calib_config
            )
            return self._compute_logmap_residuals(self.PEE_measured, estimate)

    return TiagoMocapCalibration


def restrict_to(calib, model: str) -> None:
    """Replace FIGAROH's parameter list by the class's, then drop what the frames absorb."""
    from figaroh.calibration.calibration_tools import drop_calibration_parameters
    from figaroh.calibration.parameter import BASE_TPL

    cfg = calib.calib_config
    frames = calib._frame_param_names()
    if model == "registration":
        drop_calibration_parameters(cfg, [n for n in cfg["param_name"] if n not in frames])
        return
    if model not in ("translations", "translations+offsets"):
        return
    robot_model = calib.model
    candidates = []
    for jid in cfg["actJoint_idx"]:
        name = robot_model.names[jid]
        candidates += [f"d_p{a}_{name}" for a in "xyz"]
        kind = robot_model.joints[jid].shortname()
        if model == "translations+offsets" and kind in (
            "JointModelRX",
            "JointModelRY",
            "JointModelRZ",
        ):
            candidates.append(f"d_phi{kind[-1].lower()}_{name}")
    base = [n for n in cfg["param_name"] if n in BASE_TPL]
    tip = [n for n in cfg["param_name"] if n in frames and n not in BASE_TPL]
    # the structural base mapping belongs to FIGAROH's own full_params set: not to this one
    for key in [k for k in cfg if k.startswith("base_mapping") or k == "base_frame_row_names"]:
        del cfg[key]
    cfg["param_name"] = base + candidates + tip
    calib.eliminate_absorbed_parameters()


def fit(robot_model, model: str, train: MeasurementLog, work: Path, args) -> dict:
    """FIGAROH fit of one model class on the training log; returns the calibration and timings."""
    import pinocchio as pin

    level = "joint_offset" if model in ("registration", "joint_offset") else "full_params"
    data_file = figaroh_csv(train, work / "train.csv")
    config = figaroh_config(
        work / f"{model}.yaml",
        level,
        data_file,
        train.joints,
        args.outlier_threshold,
        args.tool_frame,
        args.non_geometric,
    )
    robot = pin.RobotWrapper(robot_model.copy())
    quiet = io.StringIO()
    t0 = time.perf_counter()
    with contextlib.redirect_stdout(quiet), warnings.catch_warnings():
        warnings.simplefilter("ignore")
        calib = calibration_class()(robot, str(config))
        cfg = calib.calib_config
        cfg["known_baseframe"] = False
        cfg["known_tipframe"] = False
        calib.initialize()  # data, structural selection, absorbed-parameter elimination
        absorbed = list(cfg.get("absorbed_param_name", []))
        restrict_to(calib, model)
        absorbed += [n for n in cfg.get("absorbed_param_name", []) if n not in absorbed]
        optimise, spent = calib._optimize_with_outlier_removal, []

        def timed(*a, **k):  # the least-squares fits alone, without FIGAROH's reporting
            start = time.perf_counter()
            try:
                return optimise(*a, **k)
            finally:
                spent.append(time.perf_counter() - start)

        calib._optimize_with_outlier_removal = timed
        t1 = time.perf_counter()
        calib.solve(enable_logging=False, plotting=False, save_results=False)
    t2 = time.perf_counter()
    return {
        "calib": calib,
        "absorbed": absorbed,
        "t_setup": t1 - t0,
        "t_solve": t2 - t1,
        "t_lsq": sum(spent),
        "success": bool(calib.LM_result.success),
    }


def position_errors(calib, log: MeasurementLog) -> np.ndarray:
    """Predicted minus measured point position (K, 3) [m], FIGAROH's FK with the fitted values."""
    from figaroh.calibration.calibration_tools import calc_updated_fkm

    cfg = dict(calib.calib_config, NbSample=len(log))
    q = np.tile(np.asarray(cfg["q0"], dtype=float), (len(log), 1))
    q[:, cfg["config_idx"]] = log.q
    predicted = calc_updated_fkm(calib.model, calib.data, calib.LM_result.x, q, cfg)
    return predicted.reshape(3, -1).T - log.x


def summary(errors: np.ndarray) -> dict:
    """RMS of the error norm, per-axis RMS and max norm [mm], over measured postures."""
    e = errors[np.all(np.isfinite(errors), axis=1)] * 1e3
    norm = np.linalg.norm(e, axis=1)
    return {
        "n": int(len(e)),
        "rms_mm": float(np.sqrt(np.mean(norm**2))),
        "rms_xyz_mm": [float(v) for v in np.sqrt(np.mean(e**2, axis=0))],
        "max_mm": float(norm.max()),
    }


def posture_groups(test: MeasurementLog, train: MeasurementLog, tol=0.01, margin=0.05) -> dict:
    """Test postures by their relation to the training ones: repeated, new, out of range."""
    nearest = np.array([np.min(np.max(np.abs(train.q - q), axis=1)) for q in test.q])
    repeated = nearest < tol
    outside = np.any(
        (test.q < train.q.min(0) - margin) | (test.q > train.q.max(0) + margin), axis=1
    )
    return {"repeated": repeated, "new": ~repeated & ~outside, "out_of_range": outside & ~repeated}


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("train", type=Path, help="training session (static-posture CSV)")
    parser.add_argument("test", type=Path, nargs="+", help="held-out session(s)")
    parser.add_argument("--urdf", type=Path, default=None, help="TIAGo URDF (default: ERD's)")
    parser.add_argument("--tool-frame", default=TOOL_FRAME)
    parser.add_argument("--point", type=int, default=1, help="tracked point (x<k>,y<k>,z<k>)")
    parser.add_argument("--models", default=",".join(MODELS), help=f"subset of {MODELS}")
    parser.add_argument("--outlier-threshold", type=float, default=None, help="[m]; off if unset")
    parser.add_argument("--json", type=Path, default=None, help="write the figures here")
    parser.add_argument(
        "--base-body", default=None, help="suffix of a base body's pose columns: point in its frame"
    )
    parser.add_argument(
        "--non-geometric",
        action="store_true",
        help="FIGAROH's joint elasticity too (include_non_geometric: a gravity-torque compliance "
        "per active joint; in the joint_offset and full_params classes)",
    )
    args = parser.parse_args(argv)
    models = [m.strip() for m in args.models.split(",") if m.strip()]
    unknown = [m for m in models if m not in MODELS]
    if unknown:
        parser.error(f"unknown models {unknown}; valid: {MODELS}")

    import pinocchio as pin

    logging.getLogger("figaroh").setLevel(logging.ERROR)
    logging.getLogger("calibration").setLevel(logging.ERROR)
    urdf = args.urdf or default_urdf()
    robot_model = pin.buildModelFromUrdf(str(urdf))  # kinematics only: meshes are not needed
    train = read_static_postures(args.train, point=args.point, joints=JOINTS,
                                 base_body=args.base_body)  # fmt: skip
    tests = [read_static_postures(p, point=args.point, joints=JOINTS, base_body=args.base_body)
             for p in args.test]  # fmt: skip
    names = [p.stem.removeprefix("qualisys_").removesuffix("_static_postures") for p in args.test]
    print(
        f"FIGAROH {importlib.metadata.version('figaroh')}, Pinocchio {pin.__version__}; "
        f"URDF {urdf.name}; tool frame {args.tool_frame}; point {args.point}"
    )
    print(f"train {args.train.name}: {len(train)} postures")
    for name, log in zip(names, tests, strict=True):
        groups = posture_groups(log, train)
        counts = ", ".join(f"{k} {int(v.sum())}" for k, v in groups.items())
        print(f"test  {name}: {len(log)} postures ({counts})")

    results = {"train": str(args.train), "tests": [str(p) for p in args.test], "models": {}}
    header = f"{'model':22s} {'params':>6s} {'train':>7s} " + " ".join(
        f"{n[:15]:>15s}" for n in names
    )
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        fit(robot_model, "registration", train, Path(tmp), args)  # warm-up: FIGAROH's imports
        for model in models:
            out = fit(robot_model, model, train, Path(tmp), args)
            calib = out["calib"]
            entry = {
                "n_params": len(calib.LM_result.x),
                "params": dict(
                    zip(calib.calib_config["param_name"], calib.LM_result.x.tolist(), strict=True)
                ),
                "absorbed": out["absorbed"],
                "excluded_training_postures": list(calib.outlier_indices),
                "solver_success": out["success"],
                "t_setup_s": out["t_setup"],
                "t_solve_s": out["t_solve"],
                "t_least_squares_s": out["t_lsq"],
                "train": summary(position_errors(calib, train)),
                "test": {},
            }
            for name, log in zip(names, tests, strict=True):
                errors = position_errors(calib, log)
                entry["test"][name] = summary(errors)
                entry["test"][name]["groups"] = {
                    k: summary(errors[m]) if m.any() else None
                    for k, m in posture_groups(log, train).items()
                }
            results["models"][model] = entry
            rows.append(
                f"{model:22s} {entry['n_params']:6d} {entry['train']['rms_mm']:7.2f} "
                + " ".join(f"{entry['test'][n]['rms_mm']:15.2f}" for n in names)
                + f"   {out['t_setup'] + out['t_solve']:5.2f} s"
            )
            print(
                f"  fitted {model}: {entry['n_params']} parameters in "
                f"{out['t_setup']:.2f} s (setup) + {out['t_solve']:.2f} s (solve + report; "
                f"least squares {out['t_lsq']:.2f} s)"
                + ("" if out["success"] else "  SOLVER FAILED")
                + (f"; absorbed {out['absorbed']}" if out["absorbed"] else "")
                + (
                    f"; excluded training postures {entry['excluded_training_postures']}"
                    if entry["excluded_training_postures"]
                    else ""
                )
            )
    print(f"\nRMS position error of point {args.point} [mm] (norm; fitted on train only):")
    print(header + "   wall")
    for row in rows:
        print(row)
    print("\nheld-out max [mm] / RMS by posture group [mm] (repeated | new | out of range):")
    for model, entry in results["models"].items():
        cells = []
        for n in names:
            t = entry["test"][n]
            g = " | ".join(
                "   -" if t["groups"][k] is None else f"{t['groups'][k]['rms_mm']:4.2f}"
                for k in ("repeated", "new", "out_of_range")
            )
            cells.append(f"{n}: max {t['max_mm']:5.2f}, {g}")
        print(f"{model:22s} " + ";  ".join(cells))
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(results, indent=1))
        print(f"\nwrote {args.json}")
    return results


if __name__ == "__main__":
    main()
