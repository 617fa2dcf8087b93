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
import pytest

from adaptkin.arms.geometric_pipeline import simulate_geometry
from adaptkin.calibration.geometric_directions import (
    branch_keys,
    pivot_keys,
    still_joints,
    tool_rotations,
)
from adaptkin.calibration.geometric_fit import fit_geometry
from adaptkin.model.robot import Robot

ARM = Path(__file__).parents[1] / "data" / "test_odd_gantry.urdf"


@pytest.fixture(scope="module")
def simulation():
    nominal = Robot.from_urdf(ARM)
    # the run of the report: the controller started at the nominal base, no registration
    return simulate_geometry(nominal, "tool", "x,y,z", None, "full", True, True, None, 0.002,
                             0.005, 20.0, 1000.0, 1e-4, 2, batch=True,
                             registration_postures=0)  # fmt: skip


def still_rotations(geometry, columns, still):
    return [geometry.names[k] for k in columns if geometry.parameters[k].owner in still
            and geometry.parameters[k].kind in ("rotation", "offset")]  # fmt: skip


def test_locked_joints_rotations_are_not_chosen_for_a_translation_direction(simulation):
    geometry, run = simulation.experiment.geometry, simulation.run
    still = still_joints(geometry, run.q)
    assert still == ["j1", "j4", "j5"]
    keys = pivot_keys(geometry, still)
    frame = np.array([p.kind in ("base", "marker") for p in geometry.parameters])
    tool = np.isin(np.arange(geometry.size), tool_rotations(geometry))
    assert tool.any() and not (tool & frame).any()
    assert np.all(keys[frame] == 0) and np.all(keys[tool] == 1)  # the frames, the tool's axes
    joints = ~frame & ~tool
    assert np.all(keys[joints] > 1)
    assert np.array_equal((keys[joints] - 2) // 2, branch_keys(geometry)[joints])  # branches
    late = {n for n, k, j in zip(geometry.names, keys, joints, strict=True) if j and k % 2 == 1}
    assert late == {f"{j}.{a}" for j in still for a in ("rx", "ry", "rz", "offset")}
    fit = fit_geometry(geometry, run.q[::10], run.x[::10], None)
    assert fit.iterations < 20  # converged, not wandering along a flat valley
    rotations = [k for k in fit.identified if geometry.parameters[k].owner in still
                 and geometry.parameters[k].kind in ("rotation", "offset")]  # fmt: skip
    assert rotations == []  # a point measurement: the locked part's translations carry it
    held = simulation.held_out  # [m], the run's held-out configurations
    assert held["batch"] < 1e-4 and held["batch"] < 1.5 * held["online"], held
    assert np.abs(fit.theta).max() < 0.2  # [rad, m]: no parameter far from a plausible error


def test_the_report_and_the_plans_name_the_combinations_as_the_fit_does(simulation):
    """``simulate``'s report and a posture plan's representatives pivot in the fit's order on
    their configurations: with the still joints' rotations last, as the fit, although they
    can represent directions of these data (a tie order that leans towards them picks some;
    which the plain tie order picks is decided by round-off)."""
    from adaptkin.arms.geometric_simulation_report import geometric_simulation_report
    from adaptkin.calibration.geometric_directions import (
        identified_columns,
        pivot_order,
        preference,
    )
    from adaptkin.calibration.geometric_hints import stacked_jacobian
    from adaptkin.calibration.information import GeometricJacobian, fit_representatives

    geometry, run = simulation.experiment.geometry, simulation.run
    still = still_joints(geometry, run.q)
    J = stacked_jacobian(geometry, run.theta_final, run.q[::100], None)
    leaning = set(still_rotations(geometry, range(geometry.size), still))
    towards = np.array([1.01 if name in leaning else 1.0 for name in geometry.names])
    old = identified_columns(J, 1e-6, preference(geometry) * towards, branch_keys(geometry))
    assert still_rotations(geometry, old, still)  # they can be representatives here
    new = identified_columns(J, 1e-6, *pivot_order(geometry, run.q[::100]))
    assert still_rotations(geometry, new, still) == [] and len(new) == len(old)
    report = geometric_simulation_report(simulation)
    dependent = {line.split(":")[0] for line in report.identifiability if ": moves with" in line}
    locked = set(still_rotations(geometry, range(geometry.size), still))
    assert locked and locked <= dependent  # none of them a representative in the report
    model = GeometricJacobian(geometry, run.theta_final)
    A = model.jacobians(run.q[::100])
    with_q = fit_representatives(model, A, q=run.q[::100])
    assert still_rotations(geometry, with_q, still) == []
    assert len(fit_representatives(model, A)) == len(with_q)  # the same rank, other names
