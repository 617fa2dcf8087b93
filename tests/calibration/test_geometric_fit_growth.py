"""The batch fit redoes its identifiability analysis at the solution: directions invisible at
the nominal model (the tilts of the last joint's axis, with the tool point on that axis) but
real at the truth (the tool 5 mm off the axis, the axis tilted) are fitted; a column of
round-off never is, and neither is a direction the data do not need."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from adaptkin.calibration.geometric_fit import FitSettings, fit_geometry, predict
from adaptkin.calibration.geometric_identifiability import analyse_geometry
from adaptkin.calibration.geometric_validation import held_out_rms
from adaptkin.model.geometric_model import GeometricModel
from adaptkin.model.geometry_parameters import preset_names
from adaptkin.model.robot import Robot

sys.path.insert(0, str(Path(__file__).parent))
from test_geometric_hints import configurations, three_joint_urdf  # noqa: E402


@pytest.fixture(scope="module")
def geometry(tmp_path_factory):
    robot = Robot.from_urdf(three_joint_urdf(tmp_path_factory.mktemp("arm") / "three.urdf"))
    return GeometricModel(robot, "tool", preset_names(robot, "tool", "full"))


def truth(geometry, off_axis, tilt=0.0):
    theta = np.zeros(geometry.size)
    rng = np.random.default_rng(3)
    for k, name in enumerate(geometry.names):
        if name.startswith("j2.") or name == "j3.offset":
            theta[k] = rng.uniform(-0.005, 0.005)
    theta[geometry.names.index("tool_joint.x")] = off_axis  # [m] off j3's axis (tool frame x)
    theta[geometry.names.index("j3.rx")] = tilt  # [rad] a tilt of j3's axis
    theta[geometry.names.index("j3.ry")] = -0.5 * tilt
    return theta


def test_a_direction_the_nominal_does_not_see_is_fitted(geometry):
    q, held = configurations(geometry.robot, 80, 0), configurations(geometry.robot, 200, 1)
    at_nominal = analyse_geometry(geometry, q).base_parameters
    # the tool point is on j3's axis: its offset and tilts are not seen there
    assert not {"j3.offset", "j3.rx", "j3.ry"} & set(at_nominal)
    theta_true = truth(geometry, 0.005, tilt=0.004)
    x, _, _ = predict(geometry, theta_true, q)
    fit = fit_geometry(geometry, q, x, settings=FitSettings(outlier_threshold=None))
    assert len(fit.identified) > len(at_nominal)
    assert held_out_rms(geometry, fit.theta, theta_true, held) < 1e-9  # [m]
    # the grown set adds to the first pass's columns: none of them turns dependent after it
    # moved, and every dependent column is where it started
    assert set(at_nominal) <= {geometry.names[k] for k in fit.identified}
    assert np.all(fit.theta[fit.dependent] == 0.0)


def test_a_direction_the_data_do_not_need_is_not_added(geometry):
    """j3's offset with the tool point off its axis is, for a point, a change of the tool's
    origin (``R_z(offset) p - p``): the first pass's columns fit the truth exactly, the tilts
    that open at the solution lower the residual by round-off only, and none is added."""
    q, held = configurations(geometry.robot, 80, 0), configurations(geometry.robot, 200, 1)
    at_nominal = analyse_geometry(geometry, q).base_parameters
    theta_true = truth(geometry, 0.005)
    x, _, _ = predict(geometry, theta_true, q)
    fit = fit_geometry(geometry, q, x, settings=FitSettings(outlier_threshold=None))
    assert {geometry.names[k] for k in fit.identified} == set(at_nominal)
    assert held_out_rms(geometry, fit.theta, theta_true, held) < 1e-9  # [m]


def test_noise_alone_does_not_grow_the_model(geometry):
    """On the axis at the truth too, the noise gives the offset no direction: it stays put."""
    q = configurations(geometry.robot, 80, 0)
    theta_true = truth(geometry, 0.0)
    x, _, _ = predict(geometry, theta_true, q)
    x = x + np.random.default_rng(4).normal(0.0, 1e-4, x.shape)
    fit = fit_geometry(geometry, q, x)
    assert fit.theta[geometry.names.index("j3.offset")] == 0.0
    assert geometry.names.index("j3.offset") in fit.dependent


def test_a_locked_joints_rotations_do_not_carry_the_rigid_rest(tmp_path):
    """Joints j4, j5 locked (the task moves j1-j3): the rest of the chain is a rigid point, whose
    directions the locked joints' offsets could carry as rotations. Levenberg-Marquardt then
    drifted 1.3 rad along j4's offset to a local minimum (0.256 mm held out, noise-free); the
    translations carry them now, and the batch fit on the run is exact."""
    sys.path.insert(0, str(Path(__file__).parents[1] / "control"))
    from test_geometric_redundant import five_joint_urdf

    from adaptkin.arms.geometric_pipeline import simulate_geometry
    from adaptkin.calibration.geometric_directions import still_joints

    robot = Robot.from_urdf(five_joint_urdf(tmp_path / "five.urdf"))
    sim = simulate_geometry(robot, "tool", "x,y,z", "j1,j2,j3", "full", duration=4.0, seed=0)
    assert still_joints(sim.experiment.geometry, sim.run.q) == ["j4", "j5"]
    assert sim.held_out["online"] < 1e-9 and sim.held_out["batch"] < 1e-9  # [m]
    fit = fit_geometry(sim.experiment.geometry, sim.run.q, sim.run.x)
    names = sim.experiment.geometry.names
    rotations = {f"{j}.{a}" for j in ("j4", "j5") for a in ("rx", "ry", "rz", "offset")}
    assert not rotations & {names[k] for k in fit.identified}


def test_keeping_first_keeps_an_earlier_choice_of_duplicate_columns():
    """Of two equal columns, the one chosen before stays chosen when the pivoting is redone
    with ``keeping_first``; every other column is pivoted after the first ones."""
    from adaptkin.calibration.geometric_directions import identified_columns, keeping_first

    A = np.random.default_rng(0).normal(size=(20, 4))
    A[:, 3] = A[:, 0]  # column 3 duplicates column 0
    keys = np.array([0, 1, 0, 1])
    shifted = keeping_first(keys, [3, 1])
    assert shifted[[1, 3]].max() < shifted[[0, 2]].min()  # the first ones before the others
    chosen = identified_columns(A, 1e-6, None, shifted)
    assert 3 in chosen and 0 not in chosen and set(chosen) == {1, 2, 3}
