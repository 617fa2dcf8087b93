"""Time the static-HTML export of a 20 s, 1 kHz run: the paper's 2-link arm, the Panda, and
the UR5's full geometric model (``ur5-full``: pose task, every parameter with base and marker).

Run: ``python examples/viewer_timing.py [--duration 20] [--rate 1000] [--out DIR]
[--cases paper,panda,ur5-full]``. Prints, per case, the simulation time, the HTML write time
[s] (for ``ur5-full`` with its record's conversion and a ``robot_at`` per frame) and the file
size [MB]; the numbers in docs/viewer.md come from this script.
"""

from __future__ import annotations

import argparse
import importlib.metadata
import time
from pathlib import Path

import numpy as np

from adaptkin.model.parameters import ParameterSet
from adaptkin.model.regressor import KinematicRegressor
from adaptkin.model.robot import Robot
from adaptkin.model.starts import choose_start
from adaptkin.model.task import Task
from adaptkin.sim.experiment import Experiment
from adaptkin.sim.presets import paper_experiment
from adaptkin.sim.trajectories import JointExcitation
from adaptkin.views import write_html
from adaptkin.views.geometric_run import geometric_run_result
from adaptkin.views.geometric_scene import GeometricScene
from adaptkin.views.html_recording import scene_html, write_text

PANDA_PARAMS = ("panda_joint3.*", "panda_joint4.*")
PANDA_JOINTS = "panda_joint1,panda_joint2,panda_joint4"


def panda_experiment(duration: float, rate: float, seed: int = 0) -> Experiment:
    """Panda, hand frame, x/y/z with joints 1, 2, 4; true arm: origins of joints 3, 4 moved."""
    robots = Path(
        str(
            importlib.metadata.distribution("example-robot-data").locate_file(
                "cmeel.prefix/share/example-robot-data/robots"
            )
        )
    )
    share = robots.parents[1]
    nominal = Robot.from_urdf(robots / "panda_description/urdf/panda.urdf", [share])
    parameters = ParameterSet(nominal, PANDA_PARAMS)
    rng = np.random.default_rng(seed)
    true_robot = parameters.apply(
        nominal, parameters.nominal + rng.uniform(-0.03, 0.03, len(parameters))
    )
    task = Task.create(nominal, "panda_hand", "x,y,z", PANDA_JOINTS)
    start = choose_start(nominal, parameters, task, seed=seed)
    task = Task.create(
        nominal, "panda_hand", "x,y,z", PANDA_JOINTS, q_locked=task.configuration(start)
    )
    desired = JointExcitation(KinematicRegressor(nominal, parameters, task), start, seed=seed)
    return Experiment(
        nominal, true_robot, parameters, task, desired, q0=start, duration=duration, rate=rate
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=20.0, help="[s]")
    parser.add_argument("--rate", type=float, default=1000.0, help="[Hz]")
    parser.add_argument("--out", type=Path, default=Path("/tmp/adaptkin_timing"))
    parser.add_argument("--cases", default="paper,panda,ur5-full", help="comma-separated")
    args = parser.parse_args()
    chosen = args.cases.split(",")
    print(f"{'case':<8} {'steps':>7} {'simulate [s]':>13} {'write_html [s]':>15} {'size [MB]':>10}")
    if "ur5-full" in chosen:
        ur5_full(args)
    cases = {
        "paper": lambda: paper_experiment(duration=args.duration, rate=args.rate),
        "panda": lambda: panda_experiment(args.duration, args.rate),
    }
    for name, make in cases.items():
        if name not in chosen:
            continue
        experiment = make()
        start = time.perf_counter()
        result = experiment.run()
        simulated = time.perf_counter() - start
        start = time.perf_counter()
        path = write_html(
            result,
            experiment.nominal,
            experiment.true_robot,
            experiment.parameters,
            args.out / f"{name}.html",
        )
        written = time.perf_counter() - start
        size = path.stat().st_size / 1e6
        print(f"{name:<8} {len(result.t):>7} {simulated:>13.2f} {written:>15.2f} {size:>10.2f}")


def ur5_full(args: argparse.Namespace) -> None:
    """The ``ur5-full`` row: ``simulate --robot ur5 --model full --base --marker``'s run."""
    from adaptkin.arms.geometric_setup import geometric_arm_experiment

    nominal = Robot.from_catalogue("ur5")
    experiment = geometric_arm_experiment(
        nominal, None, "x,y,z,rx,ry,rz", None, "full", True, True,
        duration=args.duration, rate=args.rate,
    )  # fmt: skip
    start = time.perf_counter()
    run = experiment.run()
    simulated = time.perf_counter() - start
    start = time.perf_counter()
    result = geometric_run_result(experiment, run)
    html = scene_html(GeometricScene.from_experiment(experiment), result)
    path = write_text(html, args.out / "ur5-full.html")
    written = time.perf_counter() - start
    size = path.stat().st_size / 1e6
    print(f"{'ur5-full':<8} {len(run.t):>7} {simulated:>13.2f} {written:>15.2f} {size:>10.2f}")


if __name__ == "__main__":
    main()
