"""Time the full model's batch fit on a 40 s, 250 Hz log of a simulated UR5 (0.1 mm noise).

The log is the record of an online run (``geometric_arm_experiment``: origins perturbed by 5 mm
and 5 mrad, joint offsets 10 mrad, base and marker); the fit is ``fit_geometry`` on its 10 001
samples, with the 6-D poses and with the positions only.
Run: ``python examples/full_geometry_batch_timing.py``.
"""

from __future__ import annotations

import time

from adaptkin.arms.geometric_setup import geometric_arm_experiment
from adaptkin.arms.setup import load_robot
from adaptkin.calibration.geometric_fit import fit_geometry

experiment = geometric_arm_experiment(
    load_robot("ur5"), axes="x,y,z,rx,ry,rz", model="full", base=True, marker=True,
    duration=40.0, rate=250.0, noise_std=1e-4,
)  # fmt: skip
run = experiment.run()
for label, rotations in (("6-D pose", run.R), ("positions", None)):
    start = time.perf_counter()
    fit = fit_geometry(experiment.geometry, run.q, run.x, rotations)
    seconds = time.perf_counter() - start
    print(
        f"{label}: {len(run.q)} samples, {experiment.geometry.size} parameters, "
        f"{len(fit.identified)} identified, {fit.iterations} iterations, {seconds:.2f} s"
    )
