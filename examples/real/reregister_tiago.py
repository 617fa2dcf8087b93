"""TIAGo calibrations fitted on one session, judged on sessions whose tracker frame is another:
the tracker is re-registered on each (``identify --frames``), the arm's geometry and the marker
kept.

The 2021-10-26 Qualisys sessions of figaroh-examples (protocol v2's confirmation sets, frozen
but not evaluated there) are in the motion-capture *world* frame, not the base body's, so a
model fitted on the protocol's training session (2021-11-30 15:44) can be scored on them only
after the base pose (6 parameters) is fitted again on each. That is what a user does after the
tracker moved (docs/calibrating-with-the-full-model.md, section 5). Three calibrations of the
training session are compared, each written as ``calibrated.urdf`` + ``frames.json`` and then
re-registered on every test session:

* ``registration``: nominal joints, base and marker (9 parameters);
* ``FIGAROH full_params``: FIGAROH's 30 parameters (names from ``figaroh_tiago.py --json``,
  mapped as ``adaptkin_tiago_diagnostics.py`` maps them), fitted without priors: FIGAROH's own
  fit (the same figures on the protocol's sessions, docs/real-data.md section 7);
* ``adaptkin full (default)``: ``identify_geometry`` with the full preset, base and marker, and
  its default prior choice (5-fold cross-validation on the training postures);
* with ``--compliance``, ``adaptkin full + compliance``: the same with every revolute arm
  joint's gravity compliance (``identify_geometry(compliance=True)``), which ``frames.json``
  carries; re-registered with the nominal URDF's gravity torques, those the compliances refer
  to (:mod:`adaptkin.model.compliance`).

Printed per test session: the RMS and the largest norm of point 1's position error [mm] after
the re-registration. The base's six parameters are fitted on the session itself, the same for
every calibration, so the figures compare the calibrations, not the registration. Usage::

    python examples/real/reregister_tiago.py URDF TRAIN.log.csv FIGAROH.json TEST.log.csv...

(logs as written by ``tiago_session_to_log.py``; docs/real-data.md, section 9). ``--marker``
re-fits the marker too (another rigid-body definition); ``--keep-base`` with it re-fits the
marker only, for test sessions in the training session's frame (the Vicon sessions written in
their base body's frame, docs/real-data.md section 11).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin

sys.path.insert(0, str(Path(__file__).resolve().parent))
from adaptkin_tiago_diagnostics import figaroh_names  # noqa: E402

from adaptkin.calibration.frames_file import read_frames  # noqa: E402
from adaptkin.calibration.geometric_fit import FitSettings, fit_geometry, predict  # noqa: E402
from adaptkin.calibration.geometric_identification import (  # noqa: E402
    identify_geometry,
    log_arrays,
)
from adaptkin.io.logs import read_log  # noqa: E402
from adaptkin.model.geometric_model import GeometricModel  # noqa: E402
from adaptkin.model.robot import Robot  # noqa: E402

FRAME = "wrist_ft_tool_link"
#: No posture is rejected, in training or in a re-registration (the protocol removes none).
KEEP_ALL = FitSettings(outlier_threshold=None)
REGISTRATION = [f"base.{a}" for a in ("x", "y", "z", "rx", "ry", "rz")] + [
    f"marker.{a}" for a in "xyz"
]


def calibrations(
    urdf: Path, train: Path, figaroh_json: Path, out: Path,
    figaroh_models: tuple[str, ...] = ("full_params",), compliance: bool = False,
) -> dict[str, Path]:  # fmt: skip
    """Fit the calibrations (module docstring; one per FIGAROH class of ``figaroh_models``) on
    ``train``; their folders by name."""
    robot = Robot.from_urdf(urdf)
    log = read_log(train, robot=robot)
    models = json.loads(figaroh_json.read_text())["models"]
    geometry = GeometricModel(robot, FRAME, REGISTRATION)
    runs: dict[str, dict] = {"registration": {"params": REGISTRATION, "prior_scales": (None,)}}
    for model in figaroh_models:
        names = figaroh_names(geometry, list(models[model]["params"]))
        runs[f"FIGAROH {model}"] = {"params": names, "prior_scales": (None,)}
    runs["adaptkin full (default)"] = {"model": "full", "base": True, "marker": True}
    if compliance:
        runs["adaptkin full + compliance"] = {"model": "full", "base": True, "marker": True,
                                              "compliance": True}  # fmt: skip
    folders = {}
    for name, options in runs.items():
        ident = identify_geometry(robot, FRAME, log, compare=False, settings=KEEP_ALL,
                                  **options)  # type: ignore[arg-type]  # fmt: skip
        folder = out / name.split(" (")[0].lower().replace(" ", "_").replace("+", "_")
        ident.write(folder)
        folders[name] = folder
        print(f"{name}: {len(ident.fit.fitted)} parameters fitted, train RMS "
              f"{ident.fit.rms * 1e3:.2f} mm")  # fmt: skip
    return folders


def re_registered(
    folder: Path, test: Path, marker: bool, base: bool = True, nominal: Robot | None = None
) -> np.ndarray:
    """Point 1's position errors (K,) [m] on ``test`` after re-registering the base (unless not
    ``base``) and, with ``marker``, the marker (what ``identify --frames`` fits: the base and
    marker start at ``frames.json``'s, no posture rejected); the compliances of
    ``frames.json``, if any, with the gravity torques of ``nominal`` (the URDF calibrated from)."""
    robot = Robot.from_urdf(folder / "calibrated.urdf")
    log = read_log(test, robot=robot)
    params = (["base.*"] if base else []) + (["marker.*"] if marker else [])
    if not params:
        raise ValueError("re-register the base, the marker or both")
    frames = read_frames(folder / "frames.json")
    start = pin.SE3(pin.rpy.rpyToMatrix(*frames.base_rpy), frames.base_xyz)
    geometry = GeometricModel(robot, FRAME, params, base=start, marker=frames.marker_xyz,
                              compliance=frames.compliance,
                              torques=nominal)  # fmt: skip
    q, x, _ = log_arrays(robot, log)
    fit = fit_geometry(geometry, q, x, settings=KEEP_ALL)
    x_model, _, _ = predict(geometry, fit.theta, q)
    return np.linalg.norm(x_model - x, axis=1)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("urdf", type=Path)
    parser.add_argument("train", type=Path)
    parser.add_argument("figaroh_json", type=Path)
    parser.add_argument("tests", type=Path, nargs="+")
    parser.add_argument("--out", type=Path, default=Path("out/tiago/reregistered"))
    parser.add_argument(
        "--marker",
        action="store_true",
        help="re-fit the marker too (another rigid-body definition)",
    )
    parser.add_argument(
        "--keep-base",
        action="store_true",
        help="with --marker: re-fit the marker only (the test sessions share the training "
        "session's frame, e.g. a base body's)",
    )
    parser.add_argument(
        "--compliance",
        action="store_true",
        help="also calibrate adaptkin's full model with gravity compliances",
    )
    parser.add_argument(
        "--figaroh-models",
        default="full_params",
        help="FIGAROH classes of the json to calibrate with, comma-separated",
    )
    args = parser.parse_args(argv)
    if args.keep_base and not args.marker:
        parser.error("--keep-base re-fits the marker only: give --marker too")
    chosen = tuple(m.strip() for m in args.figaroh_models.split(",") if m.strip())
    folders = calibrations(args.urdf, args.train, args.figaroh_json, args.out, chosen,
                           args.compliance)  # fmt: skip
    nominal = Robot.from_urdf(args.urdf)
    for test in args.tests:
        for name, folder in folders.items():
            errors = re_registered(folder, test, args.marker, not args.keep_base, nominal)
            print(f"{test.name}: {name}: RMS {np.sqrt(np.mean(errors**2)) * 1e3:.2f} mm, "
                  f"max {errors.max() * 1e3:.1f} mm ({errors.size} postures)")  # fmt: skip


if __name__ == "__main__":
    main()
