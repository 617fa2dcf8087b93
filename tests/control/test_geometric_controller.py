"""Online calibration of the full geometric model (seeded UR5 runs, 6-D pose task)."""

from __future__ import annotations

import numpy as np
import pytest

from adaptkin.apps.accuracy_geometric import geometric_accuracy_run
from adaptkin.arms.geometric_setup import geometric_arm_experiment
from adaptkin.arms.setup import load_robot
from adaptkin.calibration.geometric_fit import fit_geometry, predict
from adaptkin.calibration.geometric_validation import held_out_rms, prediction_errors
from adaptkin.calibration.urdf_export import write_calibrated_urdf
from adaptkin.control.relinearization import RelinearizationSettings
from adaptkin.model.robot import Robot


def held_out_configurations(experiment, count=200, seed=99):
    rng = np.random.default_rng(seed)
    n = experiment.task.n_joints
    return np.array([experiment.task.configuration(rng.uniform(-np.pi, np.pi, n))
                     for _ in range(count)])  # fmt: skip


@pytest.fixture(scope="module")
def ur5():
    return load_robot("ur5")


@pytest.mark.slow
def test_noise_free_online_full_model_predicts_the_true_arm_and_exports_it(ur5, tmp_path):
    experiment = geometric_arm_experiment(
        ur5, axes="x,y,z,rx,ry,rz", model="full", duration=8.0, rate=500.0, seed=0
    )
    run = experiment.run()
    geometry, theta = experiment.geometry, run.theta_final
    Q = held_out_configurations(experiment)
    # every identifiable combination: the predictions of all measured quantities agree
    point, orientation = prediction_errors(geometry, theta, experiment.theta_true, Q)
    assert point < 1e-6 and orientation < 1e-6
    x_est, _, _ = predict(geometry, theta, Q)
    x_true, _, _ = predict(geometry, experiment.theta_true, Q)
    assert run.relinearizations > 0
    # the exported URDF reproduces the estimate, and the true arm to < 0.001 mm held out
    path = write_calibrated_urdf(
        ur5.urdf_path, tmp_path / "calibrated.urdf",
        {j: o.homogeneous for j, o in geometry.origins(theta).items()},
    )  # fmt: skip
    exported = Robot.from_urdf(path)
    base, marker = geometry.base_pose(theta), geometry.marker_position(theta)
    x_file = np.array([base.act(exported.frame_pose(q, geometry.frame).act(marker)) for q in Q])
    np.testing.assert_allclose(x_file, x_est, atol=1e-9)
    assert np.sqrt(np.mean(np.sum((x_file - x_true) ** 2, axis=1))) < 1e-6
    # the tracking error converges (to the zero-order-hold floor of the loop)
    assert np.max(np.abs(run.e[-250:, :3])) < 2e-3


@pytest.mark.slow
def test_online_full_model_with_noise_is_within_1_5x_of_the_batch_fit_on_the_same_run(ur5):
    experiment = geometric_arm_experiment(
        ur5, axes="x,y,z,rx,ry,rz", model="full", duration=8.0, rate=500.0, seed=1,
        noise_std=1e-4,
    )  # fmt: skip
    run = experiment.run()
    Q = held_out_configurations(experiment)
    geometry = experiment.geometry
    online = held_out_rms(geometry, run.theta_final, experiment.theta_true, Q)
    fit = fit_geometry(geometry, run.q, run.x, run.R)
    batch = held_out_rms(geometry, fit.theta, experiment.theta_true, Q)
    assert batch < 1e-4
    assert online <= 1.5 * batch


def test_a_rebuild_ends_within_rebuild_steps_whatever_the_reservoir_holds(ur5):
    # every re-linearisation rebuilds (refresh 0); one point per step at least, at most 20
    # steps: a rebuild from 40 points or from 400 takes the same number of steps, while
    # with one point per step alone it would never catch up with the point each step adds
    settings = RelinearizationSettings(
        refresh=0.0, refresh_ratio=0.0, chunk=1, rebuild_steps=20, min_interval=0.2
    )
    experiment = geometric_arm_experiment(
        ur5, axes="x,y,z,rx,ry,rz", model="offsets", duration=2.0, rate=250.0, seed=2,
        noise_std=1e-5, relinearization=settings,
    )  # fmt: skip
    controller = experiment.controller()
    spans: list[list[int]] = []  # [reservoir points at the start, steps it took]
    running = [False]

    class Watch:
        def __getattr__(self, name):
            return getattr(controller, name)

        def step(self, *args):
            tau = controller.step(*args)
            if controller.rebuilding and not running[0]:
                spans.append([controller.reservoir_size, 0])
            elif running[0]:
                spans[-1][1] += 1  # a step of the rebuild (the last one switches)
            running[0] = controller.rebuilding
            return tau

    experiment.run(Watch())  # type: ignore[arg-type]
    done = spans[:-1] if running[0] else spans
    assert len(done) >= 5 and done[-1][0] > 300
    assert all(steps <= 20 for _, steps in done), spans
    assert controller.refreshes == len(done)


@pytest.mark.slow
def test_designed_excitation_seed_0_ends_within_1_5x_of_its_batch_fit():
    # the run whose rebuild from about 7300 reservoir points, at 4 points a step, lasted
    # 2.4 s and left the estimate following stale information at 10 s: online / batch 2.25
    row = geometric_accuracy_run("ur5_full", 1e-4, 0, 10.0, excitation="designed")
    assert row["heldout_rms_batch_mm"] < 0.02
    assert row["heldout_rms_ratio"] <= 1.5
