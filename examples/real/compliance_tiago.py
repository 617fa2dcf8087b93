"""The TIAGo's full model with and without gravity compliances, every session as the training
session (docs/real-data.md, section 14).

Usage: ``python examples/real/compliance_tiago.py URDF SESSION.log.csv ... [--train NAME]
[--prior-log NAME] [--json OUT]`` with the logs of ``tiago_session_to_log.py``. For each
training session (default: each in turn), :func:`adaptkin.calibration.geometric_identification.
identify_geometry` fits the library's default full model (base and marker estimated, priors
chosen by 5-fold cross-validation over the training postures) and the same with
``compliance=True`` (every revolute arm joint's ``<joint>.compliance``, an offset proportional
to its gravity torque from the URDF's inertias). Printed per model: the chosen prior scale and
its cross-validated RMS (the training postures' own comparison of the two models), the training
RMS, the held-out RMS of the marker position [mm] on every other session (in the order given)
and their mean, and for the compliant model the fitted compliances [mrad/Nm] (the same robot on
every session: they should agree) and how far its written files predict from it when the
torques come from the calibrated URDF instead of the nominal one (the largest distance over the
held-out postures [mm]; :mod:`adaptkin.model.compliance`), and the range of each joint's
gravity torque over the training postures [Nm]. ``--prior-log NAME`` chooses the
prior scale on that session instead (``identify_geometry(prior_log=...)``), which is then not
scored.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pinocchio as pin

from adaptkin.calibration.frames_file import read_frames
from adaptkin.calibration.geometric_fit import predict
from adaptkin.calibration.geometric_identification import identify_geometry, log_arrays
from adaptkin.io.logs import MeasurementLog, read_log
from adaptkin.model.geometric_model import GeometricModel
from adaptkin.model.robot import Robot

FRAME = "wrist_ft_tool_link"


def session(path: Path) -> str:
    """``2021-11-30-1403`` of ``qualisys_2021-11-30-1403_static_postures.log.csv``."""
    return path.name.split("_static")[0].split("_", 1)[-1]


def held_out_rms(ident, logs: dict[str, MeasurementLog]) -> dict[str, float]:  # type: ignore[no-untyped-def]
    """Marker position RMS [mm] of the fitted model on every log."""
    out = {}
    for name, log in logs.items():
        q, x, _ = log_arrays(ident.geometry.robot, log)
        x_model, _, _ = predict(ident.geometry, ident.fit.theta, q)
        out[name] = float(np.sqrt(np.mean(np.sum((x_model - x) ** 2, axis=1))) * 1e3)
    return out


def reload_deviation(ident, logs: dict[str, MeasurementLog]) -> float:  # type: ignore[no-untyped-def]
    """Largest distance [mm], over the postures of ``logs``, between the identified model's
    prediction and that of its written ``calibrated.urdf`` + ``frames.json`` with the calibrated
    URDF's own gravity torques (what re-registering from those files alone predicts; with the
    nominal URDF's torques the two agree to round-off)."""
    with tempfile.TemporaryDirectory() as folder:
        ident.write(folder)
        frames = read_frames(Path(folder) / "frames.json")
        calibrated = Robot.from_urdf(Path(folder) / "calibrated.urdf")
        base = pin.SE3(pin.rpy.rpyToMatrix(*frames.base_rpy), frames.base_xyz)
        marker, compliance = frames.marker_xyz, frames.compliance
        reloaded = GeometricModel(calibrated, FRAME, ["base.x"], base=base, marker=marker,
                                  compliance=compliance)  # fmt: skip
        worst = 0.0
        for log in logs.values():
            q, _, _ = log_arrays(ident.geometry.robot, log)
            expected, _, _ = predict(ident.geometry, ident.fit.theta, q)
            x_file, _, _ = predict(reloaded, np.zeros(1), q)
            worst = max(worst, float(np.max(np.linalg.norm(x_file - expected, axis=1))) * 1e3)
    return worst


def run(robot: Robot, train: MeasurementLog, tests: dict[str, MeasurementLog],
        prior_log: MeasurementLog | None) -> dict[str, dict]:  # fmt: skip
    """Both models on one split: scale, CV [mm], train [mm], held out [mm], compliances."""
    rows = {}
    for label, compliance in (("full", False), ("full + compliance", True)):
        start = time.perf_counter()
        ident = identify_geometry(robot, FRAME, train, "full", True, True, compare=False,
                                  prior_log=prior_log, compliance=compliance)  # fmt: skip
        scores = ident.prior_log_rms_by_scale or ident.cv_by_scale
        names = ident.geometry.names
        rows[label] = {
            "reload_own_torques_max_mm": reload_deviation(ident, tests) if compliance else None,
            "prior_scale": ident.prior_scale,
            "score_mm": scores[str(ident.prior_scale)] * 1e3,
            "scored_by": "prior log" if ident.prior_log_rms_by_scale else "CV",
            "train_mm": ident.fit.rms * 1e3,
            "held_out_mm": held_out_rms(ident, tests),
            "torque_range_Nm": {
                name: float(np.ptp(tau))
                for (name, _, _, _), tau in zip(
                    ident.geometry.deflecting,
                    ident.geometry.gravity_torques(log_arrays(robot, train)[0]).T,
                    strict=True,
                )
            },
            "compliance_mrad_per_Nm": {
                names[k].split(".")[0]: float(ident.fit.theta[k] * 1e3)
                for k, _ in ident.geometry.compliances
                if k in ident.fit.fitted
            },  # fmt: skip
            "seconds": time.perf_counter() - start,
        }
    return rows


def main(argv: list[str]) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("urdf", type=Path)
    parser.add_argument("logs", type=Path, nargs="+", help="the sessions' log CSVs")
    parser.add_argument("--train", action="append", help="training session(s) (default: all)")
    parser.add_argument("--prior-log", help="session that chooses the prior scale")
    parser.add_argument("--json", type=Path, help="write the figures here")
    args = parser.parse_args(argv)
    robot = Robot.from_urdf(args.urdf)
    logs = {session(p): read_log(p, robot=robot) for p in args.logs}
    prior = None if args.prior_log is None else logs[args.prior_log]
    results = {}
    for name in args.train or [n for n in logs if n != args.prior_log]:
        tests = {n: log for n, log in logs.items() if n not in (name, args.prior_log)}
        print(f"train {name} ({len(logs[name])} postures), URDF {args.urdf.name}", flush=True)
        results[name] = run(robot, logs[name], tests, prior)
        for label, row in results[name].items():
            held = row["held_out_mm"]
            cells = " / ".join(f"{v:.2f}" for v in held.values())
            print(
                f"  {label:18s} scale {row['prior_scale']} ({row['scored_by']} "
                f"{row['score_mm']:.2f}), train {row['train_mm']:.2f}; held out "
                f"{' / '.join(held)}: {cells}, mean {np.mean(list(held.values())):.2f} mm "
                f"({row['seconds']:.1f} s)",
                flush=True,
            )
            if row["compliance_mrad_per_Nm"]:
                fitted = ", ".join(f"{j} {v:.3f}" for j, v in row["compliance_mrad_per_Nm"].items())
                ranges = ", ".join(f"{j} {v:.1f}" for j, v in row["torque_range_Nm"].items())
                print(f"  {'':18s} compliances [mrad/Nm]: {fitted}; the written files with the "
                      "calibrated URDF's own torques predict up to "
                      f"{row['reload_own_torques_max_mm']:.2f} mm off; range of the gravity "
                      f"torques over the training postures [Nm]: {ranges}", flush=True)  # fmt: skip
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(results, indent=2))
    return results


if __name__ == "__main__":
    main(sys.argv[1:])
