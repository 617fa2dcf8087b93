"""Time the full model's batch fit on a 40 s, 250 Hz log of a simulated UR5 (0.1 mm noise).

The log is the record of an online run (``geometric_arm_experiment``: origins perturbed by 5 mm
and 5 mrad, joint offsets 10 mrad, base and marker; 10 001 samples, 6-D poses, 0.1 mm and
1 mrad noise). Two steps:

* ``make PATH``: write that log as a CSV (``t``, the six joints, ``x, y, z, rx, ry, rz``);
* ``identify PATH``: time ``adaptkin identify --log PATH --model full --base --marker`` as the
  CLI runs it (reading the log, the fit, the default prior cross-validation, the model
  comparison, the hints, the files), in this process: wall and CPU time (user + system: on a
  shared machine the wall time also counts the other jobs), and ``fit_geometry`` alone on the
  same samples, with the 6-D poses and with the positions only.

Run::

    python examples/full_geometry_batch_timing.py make /tmp/ur5_40s.csv
    python examples/full_geometry_batch_timing.py identify /tmp/ur5_40s.csv

(docs/performance.md quotes them; ``OPENBLAS_NUM_THREADS=1`` in front of the second is the
figure for a loaded machine, where OpenBLAS's threads wait for each other.)
"""

from __future__ import annotations

import argparse
import resource
import tempfile
import time
from pathlib import Path

import numpy as np

JOINTS = (
    "shoulder_pan_joint,shoulder_lift_joint,elbow_joint,wrist_1_joint,wrist_2_joint,wrist_3_joint"
)


def cpu() -> float:
    usage = resource.getrusage(resource.RUSAGE_SELF)
    return usage.ru_utime + usage.ru_stime


def make(path: Path) -> None:
    import pinocchio as pin

    from adaptkin.arms.geometric_setup import geometric_arm_experiment
    from adaptkin.arms.setup import load_robot
    from adaptkin.io.logs import MeasurementLog

    experiment = geometric_arm_experiment(
        load_robot("ur5"), axes="x,y,z,rx,ry,rz", model="full", base=True, marker=True,
        duration=40.0, rate=250.0, noise_std=1e-4,
    )  # fmt: skip
    run = experiment.run()
    vectors = np.array([pin.log3(R) for R in run.R])
    columns = ("x", "y", "z", "rx", "ry", "rz")
    log = MeasurementLog(
        run.t, tuple(JOINTS.split(",")), run.q, columns, np.hstack([run.x, vectors])
    )
    log.write(path)
    print(f"wrote {path}: {len(run.t)} rows, {experiment.geometry.size} parameters in the truth")


def identify(path: Path) -> None:
    from click.testing import CliRunner

    from adaptkin.apps.cli import main
    from adaptkin.arms.catalogue import get_robot
    from adaptkin.calibration.geometric_fit import fit_geometry
    from adaptkin.calibration.geometric_identification import log_arrays
    from adaptkin.io.logs import read_log
    from adaptkin.model.geometric_model import GeometricModel
    from adaptkin.model.geometry_parameters import preset_names
    from adaptkin.model.robot import Robot

    urdf = get_robot("ur5").urdf_path
    with tempfile.TemporaryDirectory() as out:
        arguments = ["identify", "--urdf", str(urdf), "--log", str(path), "--frame", "tool0",
                     "--joints", JOINTS, "--axes", "x,y,z,rx,ry,rz", "--model", "full", "--base",
                     "--marker", "--out", out]  # fmt: skip
        CliRunner().invoke(main, [*arguments[:-1], str(Path(out) / "warm")])  # kernels, imports
        wall0, cpu0 = time.perf_counter(), cpu()
        result = CliRunner().invoke(main, arguments)
        wall, seconds = time.perf_counter() - wall0, cpu() - cpu0
    if result.exit_code != 0:
        raise SystemExit(result.output)
    print(result.output.strip())
    print(f"adaptkin identify --model full --base --marker: wall {wall:.2f} s, CPU {seconds:.2f} s")
    robot = Robot.from_urdf(urdf)
    q, x, R = log_arrays(robot, read_log(path, robot=robot))
    geometry = GeometricModel(robot, "tool0", preset_names(robot, "tool0", "full", True, True))
    for label, rotations in (("6-D pose", R), ("positions", None)):
        wall0, cpu0 = time.perf_counter(), cpu()
        fit = fit_geometry(geometry, q, x, rotations)
        print(
            f"fit_geometry, {label}: {len(q)} samples, {geometry.size} parameters, "
            f"{len(fit.identified)} identified, {fit.iterations} iterations, "
            f"wall {time.perf_counter() - wall0:.2f} s, CPU {cpu() - cpu0:.2f} s"
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("step", choices=["make", "identify"])
    parser.add_argument("path", type=Path)
    args = parser.parse_args()
    make(args.path) if args.step == "make" else identify(args.path)


if __name__ == "__main__":
    main()
