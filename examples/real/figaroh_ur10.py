"""FIGAROH's batch calibration of the UR10 hand-eye session, on the same 5 folds as adaptkin's.

The data and the folds (``kfold.protocol_folds``) are those of
``examples/real/ur10_hand_eye.py`` (``docs/real-data.md``, section 12): 23 postures of a camera
on the UR10's flange in a board's frame, a seeded 5-fold split of the rows. Each fold's
training rows are fitted by FIGAROH 1.0.2's ``BaseCalibration`` (frames unknown, started at
FIGAROH's closed-form guess, ``scipy`` Levenberg-Marquardt) for three model classes, FIGAROH's
names:

======================  ============================================================================
``registration``        the 12 frame parameters (base 6-D, tool 6-D): level ``full_params`` with
                        every joint parameter dropped
``joint_offset``        FIGAROH level ``joint_offset`` (frames + the offsets it keeps)
``full_params``         FIGAROH level ``full_params``: structural QR selection over 6 parameters per
                        joint origin, + frames
======================  ============================================================================

The cost is FIGAROH's SE(3) log-map residual (``_compute_logmap_residuals``: position in the
measured frame, orientation the angle-axis vector of ``R_meas^T R_est``), orientation rows
times ``--orientation-weight`` (default 0.5, the weight of figaroh-examples' UR10 cost), no
regularisation, no outlier exclusion. The held-out rows are predicted with FIGAROH's own forward
kinematics at the fitted values (frames carried over) and scored as adaptkin's are: RMS over
postures of the position error norm [mm] and of the geodesic orientation error [deg].

With ``--adaptkin-refit``, each fold's ``full_params`` names are also mapped to adaptkin's
(``d_p<a>_<joint>``, a translation along the joint frame's axis ``a``, to the parent-frame
translation along the same axis; ``d_phi<a>_<joint>`` to ``<joint>.r<a>``; the 6-D tool frame to
``marker.*`` and the rotations of ``--tool-joint``'s origin, in ``tool0``) and fitted by
:func:`adaptkin.calibration.geometric_fit.fit_geometry` at the same weight: the same figure
means the two solvers agree, and a difference from adaptkin's own full model is the choice of
parameters, not the solver.

Usage::

    python examples/real/figaroh_ur10.py URDF calibration.csv [--orientation-weight 0.5]
        [--models registration,joint_offset,full_params] [--adaptkin-refit] [--json out.json]
"""

from __future__ import annotations

import argparse
import contextlib
import importlib.metadata
import io
import logging
import sys
import tempfile
import warnings
from pathlib import Path

import numpy as np
import pinocchio as pin

sys.path.insert(0, str(Path(__file__).resolve().parent))

from adaptkin_tiago_diagnostics import figaroh_names  # noqa: E402
from kfold import pose_errors, protocol_folds, rows, write_json  # noqa: E402

from adaptkin.calibration.geometric_validation import orientation_errors  # noqa: E402

MODELS = ("registration", "joint_offset", "full_params")
JOINTS = ("shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint",
          "wrist_2_joint", "wrist_3_joint")  # fmt: skip
POSE = ("x1", "y1", "z1", "phix1", "phiy1", "phiz1")


def read_rows(path: Path) -> tuple[list[str], np.ndarray]:
    """The CSV's header and its rows as floats."""
    lines = [line for line in path.read_text().splitlines() if line.strip()]
    header = [h.strip() for h in lines[0].split(",")]
    return header, np.array([[float(c) for c in line.split(",")] for line in lines[1:]])


def unified_config(path: Path, level: str, data_file: Path, robot: str, joints, tool_frame: str,
                   marker: dict, non_geometric: bool = False) -> Path:  # fmt: skip
    """A FIGAROH 1.x unified config (schema 2.0) of one marker on ``tool_frame`` (chain from
    ``universe``), the ``joints`` active, no outlier exclusion, written to ``path``; with
    ``non_geometric``, FIGAROH's joint elasticity (``include_non_geometric``)."""
    import yaml

    calibration = {
        "enabled": True,
        "parameters": {
            "calibration_level": level,
            "include_non_geometric": non_geometric,
            "outlier_threshold": None,
        },  # fmt: skip
        "kinematics": {"base_frame": "universe", "tool_frame": tool_frame},
        "measurements": {
            "markers": [marker],
            "poses": {"base_pose": [0.0] * 6, "tool_pose": [0.0] * 6},
        },
        "data": {"source_file": str(data_file), "validation_data_file": ""},
    }
    document = {
        "_metadata": {"schema_version": "2.0", "config_type": "robot_configuration"},
        "robot": {"name": robot, "properties": {"joints": {"active_joints": list(joints)}}},
        "tasks": {"calibration": calibration},
    }
    path.write_text(yaml.safe_dump(document, sort_keys=False))
    return path


def add_non_geometric(parser: argparse.ArgumentParser) -> None:
    """The drivers' ``--non-geometric`` (FIGAROH's joint elasticity)."""
    parser.add_argument(
        "--non-geometric", action="store_true",
        help="FIGAROH's joint elasticity too (include_non_geometric; not with --adaptkin-refit)",
    )  # fmt: skip


def check_non_geometric(parser: argparse.ArgumentParser, args: argparse.Namespace) -> None:
    """``--adaptkin-refit`` maps FIGAROH's geometric names only: refused with
    ``--non-geometric``."""
    if args.non_geometric and args.adaptkin_refit:
        parser.error("--adaptkin-refit maps geometric names only: not with --non-geometric")


def config(path: Path, level: str, data_file: Path, non_geometric: bool = False) -> Path:
    """The UR10's config: the 6-D pose of the camera on wrist_3_link's tool (``non_geometric``:
    FIGAROH's joint elasticity too)."""
    marker = {"name": "camera", "reference_joint": "wrist_3_joint", "measurable_dof": [True] * 6}
    return unified_config(path, level, data_file, "ur10", JOINTS, "wrist_3_link", marker,
                          non_geometric)  # fmt: skip


def calibration_class(weight: float):
    """BaseCalibration whose cost is the log-map residual, orientation rows times ``weight``."""
    from figaroh.calibration import BaseCalibration
    from figaroh.calibration.calibration_tools import calc_updated_fkm

    class HandEyeCalibration(BaseCalibration):
        def cost_function(self, var):
            estimate = calc_updated_fkm(self.model, self.data, var, self.q_measured,
                                        self.calib_config)  # fmt: skip
            r = self._compute_logmap_residuals(self.PEE_measured, estimate)
            n = self.calib_config["NbSample"]
            r = r.copy()
            r[3 * n :] *= weight  # DOF-major: x, y, z, then the three orientation components
            return r

    return HandEyeCalibration


def initialized(calibration, robot_model, model: str, header, rows: np.ndarray, work: Path,
                make_config, non_geometric: bool = False):  # fmt: skip
    """A FIGAROH calibration of one model class, ready to solve on ``rows`` (FIGAROH's CSV
    layout): the rows written as its data file, the config ``make_config(path, level,
    data_file, non_geometric)`` (``non_geometric``: FIGAROH's joint elasticity too), the class
    ``calibration`` built on a copy of ``robot_model`` with the base and tool frames unknown
    and initialised; for ``registration``, every joint parameter dropped (the frames' alone).
    Returns it with FIGAROH's prints and warnings silenced."""
    from figaroh.calibration.calibration_tools import drop_calibration_parameters

    data_file = work / "train.csv"
    lines = [",".join(header), *(",".join(repr(float(v)) for v in row) for row in rows)]
    data_file.write_text("\n".join(lines) + "\n")
    level = "joint_offset" if model == "joint_offset" else "full_params"
    path = make_config(work / f"{model}.yaml", level, data_file, non_geometric)
    with contextlib.redirect_stdout(io.StringIO()), warnings.catch_warnings():
        warnings.simplefilter("ignore")
        calib = calibration(pin.RobotWrapper(robot_model.copy()), str(path))
        cfg = calib.calib_config
        cfg["known_baseframe"] = False
        cfg["known_tipframe"] = False
        calib.initialize()
        if model == "registration":
            frames = calib._frame_param_names()
            drop_calibration_parameters(cfg, [n for n in cfg["param_name"] if n not in frames])
    return calib


def solved(calib):
    """``calib`` solved by FIGAROH (Levenberg-Marquardt), its prints and warnings silenced."""
    with contextlib.redirect_stdout(io.StringIO()), warnings.catch_warnings():
        warnings.simplefilter("ignore")
        calib.solve(enable_logging=False, plotting=False, save_results=False)
    return calib


def fit(robot_model, model: str, header, rows: np.ndarray, work: Path, weight: float,
        non_geometric: bool = False):  # fmt: skip
    """FIGAROH fit of one model class on ``rows`` (FIGAROH's CSV layout); ``non_geometric``:
    with FIGAROH's joint elasticity."""
    return solved(initialized(calibration_class(weight), robot_model, model, header, rows, work,
                              config, non_geometric))  # fmt: skip


def figaroh_pose_errors(calib, header, table: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Position error norms [mm] and geodesic orientation errors [deg] of the rows ``table``
    (FIGAROH's layout), FIGAROH's model at its fitted values."""
    from figaroh.calibration.calibration_tools import calc_updated_fkm

    cfg = dict(calib.calib_config, NbSample=len(table))
    q = np.tile(np.asarray(cfg["q0"], dtype=float), (len(table), 1))
    q[:, cfg["config_idx"]] = table[:, [header.index(j) for j in JOINTS]]
    predicted = calc_updated_fkm(calib.model, calib.data, calib.LM_result.x, q, cfg)
    predicted = np.asarray(predicted).reshape(6, -1).T
    measured = table[:, [header.index(c) for c in POSE]]
    position = np.linalg.norm(predicted[:, :3] - measured[:, :3], axis=1) * 1e3
    R_measured, R_model = (
        [pin.rpy.rpyToMatrix(*r) for r in a[:, 3:]] for a in (measured, predicted)
    )
    return position, np.degrees(orientation_errors(R_measured, R_model))


def adaptkin_refit(args, names_by_fold) -> dict:
    """FIGAROH's per-fold sets fitted by adaptkin's ``fit_geometry`` (module docstring)."""
    from adaptkin.calibration.geometric_fit import FitSettings, fit_geometry
    from adaptkin.calibration.geometric_identification import log_arrays
    from adaptkin.io.mocap import read_static_postures
    from adaptkin.model.geometric_model import GeometricModel
    from adaptkin.model.geometry_parameters import preset_names
    from adaptkin.model.robot import Robot

    robot = Robot.from_urdf(args.urdf)
    log = read_static_postures(args.data, robot=robot, orientation=True)
    full = GeometricModel(robot, "tool0", preset_names(robot, "tool0", "full", True, True))
    settings = FitSettings(orientation_weight=args.orientation_weight, outlier_threshold=None)
    frames = ["base.*", "marker.*", *(f"{args.tool_joint}.r{a}" for a in "xyz")]
    position, orientation = [], []
    for held, names in zip(protocol_folds(len(log)), names_by_fold, strict=True):
        train = np.setdiff1d(np.arange(len(log)), held)
        geometry = GeometricModel(robot, "tool0", figaroh_names(full, names, frames))
        fit = fit_geometry(geometry, *log_arrays(robot, rows(log, train)), settings=settings)
        p, o = pose_errors(robot, geometry, fit.theta, rows(log, held))
        position += list(p)
        orientation += list(o)
    p, o = np.array(position), np.array(orientation)
    return {"position_rms_mm": float(np.sqrt(np.mean(p**2))),
            "orientation_rms_deg": float(np.sqrt(np.mean(o**2)))}  # fmt: skip


def main(argv: list[str] | None = None) -> list[dict]:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("urdf", type=Path)
    parser.add_argument("data", type=Path, help="figaroh-examples' ur10 data/calibration.csv")
    parser.add_argument("--orientation-weight", type=float, default=0.5)
    parser.add_argument("--models", default=",".join(MODELS))
    parser.add_argument(
        "--adaptkin-refit", action="store_true", help="also fit FIGAROH's sets with adaptkin"
    )
    parser.add_argument(
        "--tool-joint", default="flange-tool0", help="with --adaptkin-refit: turns the camera"
    )
    add_non_geometric(parser)
    parser.add_argument("--json", type=Path)
    args = parser.parse_args(argv)
    check_non_geometric(parser, args)

    logging.getLogger("figaroh").setLevel(logging.ERROR)
    robot_model = pin.buildModelFromUrdf(str(args.urdf))  # kinematics only
    header, table = read_rows(args.data)
    print(f"FIGAROH {importlib.metadata.version('figaroh')}, Pinocchio {pin.__version__}; "
          f"{args.data.name}: {len(table)} postures; orientation weight "
          f"{args.orientation_weight} m/rad; pooled RMS (max) over the 5 folds' held-out "
          "rows")  # fmt: skip
    results = []
    with tempfile.TemporaryDirectory() as tmp:
        for model in args.models.split(","):
            position, orientation, counts, names = [], [], set(), []
            for held in protocol_folds(len(table)):
                train = np.setdiff1d(np.arange(len(table)), held)
                calib = fit(robot_model, model, header, table[train], Path(tmp),
                            args.orientation_weight, args.non_geometric)  # fmt: skip
                counts.add(len(calib.LM_result.x))
                names.append(list(calib.calib_config["param_name"]))
                p, o = figaroh_pose_errors(calib, header, table[held])
                position += list(p)
                orientation += list(o)
            p, o = np.array(position), np.array(orientation)
            result = {"model": model, "parameters": sorted(counts),
                      "position_rms_mm": float(np.sqrt(np.mean(p**2))),
                      "position_max_mm": float(p.max()),
                      "orientation_rms_deg": float(np.sqrt(np.mean(o**2))),
                      "orientation_max_deg": float(o.max())}  # fmt: skip
            if model == "full_params" and args.adaptkin_refit:
                result["adaptkin_refit"] = adaptkin_refit(args, names)
            results.append(result)
            print(f"  {model:14s} {result['parameters']} parameters: position "
                  f"{result['position_rms_mm']:.3f} ({result['position_max_mm']:.1f}) mm, "
                  f"orientation {result['orientation_rms_deg']:.3f} "
                  f"({result['orientation_max_deg']:.2f}) deg", flush=True)  # fmt: skip
            if "adaptkin_refit" in result:
                refit = result["adaptkin_refit"]
                print(f"  {'':14s} the same sets fitted by adaptkin's fit_geometry: position "
                      f"{refit['position_rms_mm']:.3f} mm, orientation "
                      f"{refit['orientation_rms_deg']:.3f} deg")  # fmt: skip
    write_json(args.json, results)
    return results


if __name__ == "__main__":
    main()
