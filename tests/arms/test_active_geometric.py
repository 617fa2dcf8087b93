"""The active excitation on the full geometric model: its prediction is the model's Jacobian at
the controller's current estimate (finite differences), its choice maximises the criterion there
within the limits and moves with the estimate, and a short UR5 run chooses from the estimate of
each segment's start while tracking."""

from __future__ import annotations

import functools

import numpy as np
import pinocchio as pin
import pytest

from adaptkin.arms.active_excitation import ActiveExcitation
from adaptkin.arms.active_information import GeometricSource, TranslationSource
from adaptkin.arms.excitation_design import excitation_limits
from adaptkin.arms.excitation_geometric import GeometricInformation
from adaptkin.arms.setup import default_joints, load_robot
from adaptkin.exceptions import InvalidArgument
from adaptkin.model.geometric_model import GeometricModel
from adaptkin.model.geometry_parameters import preset_names
from adaptkin.model.parameters import ParameterSet
from adaptkin.model.regressor import KinematicRegressor
from adaptkin.model.task import Task, parse_axes
from adaptkin.sim.fourier_excitation import FourierExcitation

Q0 = np.array([0.4, -1.2, 1.5, -1.9, -1.4, 0.3])
VELOCITY, ACCELERATION = 0.6, 4.0


class Holder:
    """What the active choice reads of a controller: its estimate and information."""

    def __init__(self, theta: np.ndarray, S: np.ndarray) -> None:
        self.phi_hat = theta
        self.stack = type("Stack", (), {"S": S})()


@pytest.fixture(scope="module")
def ur5_full():
    """The UR5's full model on its 6-D pose task, a base motion well inside the limits, and
    the active excitation around it on the full model's information."""
    robot = load_robot("ur5")
    joints = default_joints(robot, "tool0", parse_axes("x,y,z,rx,ry,rz"))
    task = Task.create(robot, "tool0", "x,y,z,rx,ry,rz", joints, robot.neutral())
    geometry = GeometricModel(robot, "tool0", preset_names(robot, "tool0", "full"))
    regressor = KinematicRegressor(robot, ParameterSet(robot, ["shoulder_pan_joint.x"]), task)
    rng = np.random.default_rng(4)
    a, b = 0.03 * rng.normal(size=(6, 3)), 0.03 * rng.normal(size=(6, 3))
    a[:, 0] -= a.sum(axis=1)  # at rest at t = 0
    base = FourierExcitation(regressor, Q0, a, b, 0.2)
    limits = excitation_limits(robot, task, Q0, velocity=VELOCITY, acceleration=ACCELERATION)
    source = GeometricSource(GeometricInformation(geometry, task, samples=60, seed=1))
    active = ActiveExcitation(regressor, base, limits, seed=5, source=source)
    return robot, task, geometry, base, limits, active


def far_estimate(geometry: GeometricModel, seed: int = 0) -> np.ndarray:
    """A seeded estimate far from nominal: 2 cm and 0.1 rad per parameter."""
    scale = np.array([0.02 if p.unit == "m" else 0.1 for p in geometry.parameters])
    return np.random.default_rng(seed).normal(0.0, 1.0, geometry.size) * scale


def test_the_prediction_is_the_finite_difference_of_the_measurement_at_the_estimate(ur5_full):
    robot, task, geometry, _, _, active = ur5_full
    source = active.source
    theta = far_estimate(geometry)
    source.current(Holder(theta, np.zeros((geometry.size,) * 2)))
    np.testing.assert_array_equal(source.information.theta, theta)  # moved to the estimate
    rng = np.random.default_rng(2)
    Q = Q0 + 0.4 * rng.normal(size=(3, 6))
    A = source.information.jacobians(Q)  # (K, 6, r): positions, then orientations * w_R
    h = 1e-6
    for k, q in enumerate(Q):
        full = task.configuration(q)
        for i, column in enumerate(source.columns):
            step = np.zeros(geometry.size)
            step[column] = h
            x_plus, R_plus = geometry.measure(full, theta + step)
            x_minus, R_minus = geometry.measure(full, theta - step)
            position = (x_plus - x_minus) / (2 * h)
            rotation = pin.log3(R_plus @ R_minus.T) / (2 * h)
            expected = np.concatenate([position, 0.1 * rotation])
            np.testing.assert_allclose(A[k, :, i], expected, atol=1e-6)
    # and the Jacobian at the estimate is not the nominal one (the test can tell them apart)
    nominal = GeometricInformation(geometry, task, samples=60, seed=1)
    assert np.abs(nominal.jacobians(Q) - A).max() > 1e-3
    assert np.abs(nominal.weight - source.weight).max() > 1e-3 * np.abs(nominal.weight).max()


def test_the_choice_maximises_the_criterion_at_the_estimate_within_the_limits(ur5_full):
    robot, task, geometry, base, limits, active = ur5_full
    source = active.source
    r, p = source.size, geometry.size
    theta = far_estimate(geometry)
    changed, largest = 0, 0.0
    for k in range(0, r, 3):
        S = np.eye(p) * 1e4  # held information rich in every direction but one
        S[source.columns[k], source.columns[k]] = 0.0
        active.observe(0.0, Holder(np.zeros(p), S))
        nominal_choice = active.deviations[0]
        active.observe(0.0, Holder(theta, S))  # t = 0: afresh, the same candidates
        chosen = active.deviations[0]
        S_I = S[np.ix_(source.columns, source.columns)]
        best = active._score(S_I + active.segment_information(0.0, chosen))
        for other in (np.zeros(6), nominal_choice):  # the base and the nominal model's choice
            assert best >= active._score(S_I + active.segment_information(0.0, other)) - 1e-12
        changed += not np.allclose(chosen, nominal_choice)
        largest = max(largest, float(np.abs(chosen).max()))
        times = np.linspace(0.0, active.segment, 201)
        motion = [np.array(m) for m in zip(*(active.joint_motion(t) for t in times), strict=True)]
        q, qdot, qddot = motion
        assert np.all(q >= limits.lower - 1e-9) and np.all(q <= limits.upper + 1e-9)
        assert np.all(np.abs(qdot) <= VELOCITY + 1e-9)
        assert np.all(np.abs(qddot) <= ACCELERATION + 1e-9)
        for x, y in zip(active.joint_motion(active.segment), base.joint_motion(0.5), strict=True):
            np.testing.assert_allclose(x, y, atol=1e-9)  # back on the base at the segment's end
    assert largest > 0.01  # [rad] it does deviate
    assert changed >= 2  # far from nominal, the estimate's information changes the choice


def test_a_short_ur5_run_chooses_from_each_segments_estimate_and_tracks(monkeypatch):
    import adaptkin.arms.excitations as excitations
    from adaptkin.arms.geometric_setup import geometric_arm_experiment

    # the wiring is tested here, not the design's quality: a short optimisation
    short = functools.partial(excitations.design_excitation, starts=1, maxiter=5)
    monkeypatch.setattr(excitations, "design_excitation", short)
    robot = load_robot("ur5")
    runs = {}
    for kind in ("designed", "active"):
        experiment = geometric_arm_experiment(
            robot, "tool0", "x,y,z,rx,ry,rz", model="full", duration=1.6, rate=250.0,
            noise_std=1e-4, excitation=kind, seed=3,
        )  # fmt: skip
        runs[kind] = (experiment, experiment.run())
    experiment, run = runs["active"]
    active = experiment.excitation
    assert isinstance(active, ActiveExcitation) and isinstance(active.source, GeometricSource)
    estimates = active.source.estimates
    assert len(estimates) == len(active.chosen) == 4  # segments at 0, 0.5, 1.0, 1.5 s
    np.testing.assert_array_equal(estimates[0], 0.0)  # the initial estimate
    for i, estimate in enumerate(estimates[1:], start=1):  # the estimate before the step at t_i
        k = int(round(i * active.segment * experiment.rate))
        np.testing.assert_array_equal(estimate, run.theta[k - 1][experiment.columns])
    assert np.abs(estimates[-1]).max() > 1e-3  # the run has moved the estimate
    assert any(np.abs(d).max() > 1e-3 for d in active.deviations)
    again = experiment.run()  # a second run starts afresh: the same choices, the same run
    assert len(active.source.estimates) == 4
    np.testing.assert_array_equal(again.theta, run.theta)

    def tracking(record) -> float:
        return float(np.linalg.norm(record.e[record.t >= 1.0][:, :3], axis=1).max())

    # the deviations are small and smooth: tracking as with the designed motion (within 50 %)
    assert tracking(run) <= 1.5 * tracking(runs["designed"][1])
    assert tracking(run) < 0.015  # [m], the nominal model's error decaying at K_e


def test_bad_controllers_and_settings_are_refused(ur5_full):
    robot, task, geometry, base, limits, active = ur5_full
    p = geometry.size
    with pytest.raises(InvalidArgument, match="phi_hat"):
        active.source.current(Holder(np.zeros(p - 1), np.zeros((p - 1, p - 1))))
    with pytest.raises(InvalidArgument, match="phi_hat"):
        active.source.current(Holder(np.full(p, np.nan), np.zeros((p, p))))
    with pytest.raises(InvalidArgument, match="stack.S"):
        active.source.current(Holder(np.zeros(p), np.zeros((p, p - 1))))
    with pytest.raises(InvalidArgument, match="tolerance"):
        GeometricSource(active.source.information, tolerance=-1.0)
    regressor = active.regressor
    with pytest.raises(InvalidArgument, match="weight"):  # heldout without M
        ActiveExcitation(regressor, base, limits, source=TranslationSource(regressor, None))


def test_simulate_runs_the_full_model_with_the_active_excitation(tmp_path, monkeypatch):
    import json

    from click.testing import CliRunner

    import adaptkin.arms.excitations as excitations
    from adaptkin.apps.cli import main

    short = functools.partial(excitations.design_excitation, starts=1, maxiter=5)
    monkeypatch.setattr(excitations, "design_excitation", short)
    out = tmp_path / "sim"
    done = CliRunner().invoke(main, [
        "simulate", "--robot", "ur5", "--model", "full", "--axes", "x,y,z,rx,ry,rz",
        "--excitation", "active", "--duration", "2.5", "--rate", "250", "--noise", "0.0001",
        "--no-plots", "--out", str(out),
    ])  # fmt: skip
    assert done.exit_code == 0, done.output
    assert "largest position tracking error after 2 s" in done.output
    summary = json.loads((out / "summary.json").read_text())
    assert 0 < summary["tracking_error_position_max_after_2s_m"] < 0.015
    assert summary["held_out_rms_m"]["online"] < summary["held_out_rms_m"]["nominal"]
