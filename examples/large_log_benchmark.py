"""Time and peak memory of reading and identifying a large log, and of a long simulated run.

Three steps, each in a fresh process so that its peak resident memory is its own:

* ``make``: a UR5 log of ROWS samples at 20 kHz (0.1 mm noise, 5 % dropouts, 5 glitches;
  :func:`adaptkin.sim.simulated_log.simulate_log`) written to PATH;
* ``identify``: ``read_log`` and ``identify_from_log`` on it (every origin translation on the
  ``tool0`` chain, the default :class:`~adaptkin.calibration.identify_settings.IdentifySettings`),
  as ``adaptkin identify`` runs them;
* ``simulate``: ``adaptkin simulate --robot ur5 --axes x,y,z,rx,ry,rz --duration D`` (and the
  size of its ``run.npz``).

Each prints wall time, CPU time (user + system: on a shared machine the wall time also counts the
other jobs) and the peak resident set size. Run::

    python examples/large_log_benchmark.py make /tmp/log1m.csv --rows 1000000
    python examples/large_log_benchmark.py identify /tmp/log1m.csv
    python examples/large_log_benchmark.py simulate /tmp/long_run --duration 600

(docs/performance.md quotes them).
"""

from __future__ import annotations

import argparse
import resource
import time
from pathlib import Path

import numpy as np

Q0 = np.array([0.0, -1.2, 1.2, -1.5, -1.5, 0.0])  # [rad]


def report(label: str, wall0: float, cpu0: float) -> None:
    usage = resource.getrusage(resource.RUSAGE_SELF)
    cpu = usage.ru_utime + usage.ru_stime - cpu0
    print(f"{label}: wall {time.perf_counter() - wall0:.2f} s, CPU {cpu:.2f} s, "
          f"peak RSS {usage.ru_maxrss / 1024:.0f} MB")  # fmt: skip


def ur5():  # type: ignore[no-untyped-def]
    from adaptkin.arms.catalogue import get_robot
    from adaptkin.calibration.identifiability import chain_parameter_names
    from adaptkin.model.parameters import ParameterSet
    from adaptkin.model.robot import Robot
    from adaptkin.model.task import Task

    entry = get_robot("ur5")
    nominal = Robot.from_urdf(entry.urdf_path)
    parameters = ParameterSet(nominal, chain_parameter_names(nominal, "tool0"))
    task = Task.create(nominal, "tool0", "x,y,z", entry.joints, square=False)
    return nominal, parameters, task


def make(path: Path, rows: int) -> None:
    from adaptkin.sim.simulated_log import SensorModel, excitation, jittered_times, simulate_log

    nominal, parameters, task = ur5()
    rng = np.random.default_rng(7)
    phi_true = parameters.nominal + rng.normal(0.0, 1e-3, size=len(parameters))
    true_robot = parameters.apply(nominal, phi_true)
    rate = 20000.0
    times = jittered_times((rows - 1) / rate, rate, seed=1)[:rows]
    q = excitation(times, Q0, 1.0, seed=2)
    simulate_log(true_robot, task, times, q, SensorModel(), seed=3).write(path)
    print(f"wrote {path}: {len(times)} rows, {path.stat().st_size / 1e6:.0f} MB")


def identify(path: Path) -> None:
    from adaptkin.calibration.log_identification import identify_from_log
    from adaptkin.io.logs import read_log

    nominal, parameters, task = ur5()
    wall0 = time.perf_counter()
    usage = resource.getrusage(resource.RUSAGE_SELF)
    cpu0 = usage.ru_utime + usage.ru_stime
    log = read_log(path, robot=nominal)
    report(f"read_log ({len(log)} rows)", wall0, cpu0)
    ident = identify_from_log(nominal, parameters, task, log)
    report("read_log + identify_from_log", wall0, cpu0)
    print(f"rank {ident.absolute_fit.rank}, residual std {ident.absolute_fit.sigma * 1e3:.4f} mm, "
          f"{ident.missing} missing measurements")  # fmt: skip


def simulate(out: Path, duration: float) -> None:
    from click.testing import CliRunner

    from adaptkin.apps.cli import main

    wall0 = time.perf_counter()
    result = CliRunner().invoke(
        main,
        ["simulate", "--robot", "ur5", "--axes", "x,y,z,rx,ry,rz", "--duration", str(duration),
         "--no-plots", "--out", str(out)],
    )  # fmt: skip
    if result.exit_code != 0:
        raise SystemExit(result.output)
    report(f"simulate --duration {duration:g}", wall0, 0.0)
    print(f"run.npz: {(out / 'run.npz').stat().st_size / 1e6:.1f} MB")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("step", choices=["make", "identify", "simulate"])
    parser.add_argument("path", type=Path)
    parser.add_argument("--rows", type=int, default=1_000_000)
    parser.add_argument("--duration", type=float, default=600.0)
    args = parser.parse_args()
    if args.step == "make":
        make(args.path, args.rows)
    elif args.step == "identify":
        identify(args.path)
    else:
        simulate(args.path, args.duration)


if __name__ == "__main__":
    main()
