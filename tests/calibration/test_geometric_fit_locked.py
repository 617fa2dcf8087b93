"""The batch fit on data where some of the chain's joints never move (locked joints).

With a joint still, the rigid rest of the chain is seen as a point, and its origin rotations'
columns are close to combinations of translations. Chosen as a representative, such a rotation
made the fit nonlinear where it need not be: on the test gantry arm's seed-2 run (rail, j2 and
j3 moving; j1, j4 and j5 still) Levenberg-Marquardt ran its 50 steps and drove ``j4.rx`` to
-0.98 rad, 1.48 mm off held out. The still joints' rotations and offsets now come last in the
pivoting (:func:`adaptkin.calibration.geometric_directions.pivot_keys`).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from adaptkin.arms.geometric_pipeline import simulate_geometry
from adaptkin.calibration.geometric_directions import branch_keys, pivot_keys, still_joints
from adaptkin.calibration.geometric_fit import fit_geometry
from adaptkin.model.robot import Robot

ARM = Path(__file__).parents[1] / "data" / "test_odd_gantry.urdf"


def test_locked_joints_rotations_are_not_chosen_for_a_translation_direction():
    nominal = Robot.from_urdf(ARM)
    # the run of the report: the controller started at the nominal base, no registration
    simulation = simulate_geometry(nominal, "tool", "x,y,z", None, "full", True, True, None,
                                   0.002, 0.005, 20.0, 1000.0, 1e-4, 2, batch=True,
                                   registration_postures=0)  # fmt: skip
    geometry, run = simulation.experiment.geometry, simulation.run
    still = still_joints(geometry, run.q)
    assert still == ["j1", "j4", "j5"]
    keys = pivot_keys(geometry, still)
    assert np.array_equal(keys // 2, branch_keys(geometry))  # the branch classes kept
    late = {n for n, k in zip(geometry.names, keys, strict=True) if k % 2}
    assert late == {f"{j}.{a}" for j in still for a in ("rx", "ry", "rz", "offset")}
    fit = fit_geometry(geometry, run.q[::10], run.x[::10], None)
    assert fit.iterations < 20  # converged, not wandering along a flat valley
    rotations = [k for k in fit.identified if geometry.parameters[k].owner in still
                 and geometry.parameters[k].kind in ("rotation", "offset")]  # fmt: skip
    assert rotations == []  # a point measurement: the locked part's translations carry it
    held = simulation.held_out  # [m], the run's held-out configurations
    assert held["batch"] < 1e-4 and held["batch"] < 1.5 * held["online"], held
    assert np.abs(fit.theta).max() < 0.2  # [rad, m]: no parameter far from a plausible error
