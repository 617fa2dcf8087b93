"""The streaming controller in a user's loop: bad inputs, missing samples, gaps, save/restore,
recording."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from adaptkin.control.controller import AdaptiveController
from adaptkin.exceptions import InvalidArgument
from adaptkin.io.logs import LogWriter, read_log
from adaptkin.sim.presets import paper_experiment

SRC = Path(__file__).resolve().parents[2] / "src"


def make_loop(seed: int = 0, outlier_ratio: float | None = None, absolute_points: bool = False):
    """A controller, and a function giving the true arm's measurement at q."""
    experiment = paper_experiment()
    if outlier_ratio is not None:
        experiment.settings = replace(experiment.settings, outlier_ratio=outlier_ratio)
    if absolute_points:
        experiment.settings = replace(experiment.settings, absolute_points=True)
    controller = experiment.controller()
    model = experiment.true_robot.model
    data = model.createData()
    fid = experiment.true_frame_id

    def measure(q: np.ndarray) -> np.ndarray:
        pin.framesForwardKinematics(model, data, q)
        return data.oMf[fid].translation[:2].copy()

    return experiment, controller, measure


def run_steps(controller, experiment, measure, q, t0, steps, rng, missing=0.05, writer=None):
    """Jittered 1 kHz loop with dropped measurements, each sample handed to ``writer`` if
    given; returns (q, t)."""
    t = t0
    for _ in range(steps):
        x = measure(q)
        if rng.uniform() < missing:
            x = None if rng.uniform() < 0.5 else np.full(2, np.nan)
        xd, xd_dot = experiment.trajectory.sample(t)
        tau = controller.step(t, q, x, xd, xd_dot)
        if writer is not None:
            writer.append(t, q, x)
        dt = 1e-3 * rng.uniform(0.7, 1.3)
        q = q + np.asarray(tau) * dt
        t += dt
    return q, t


def states_equal(a: dict, b: dict) -> bool:
    """Same keys, and every value equal bit for bit (NaN included)."""
    return a.keys() == b.keys() and all(
        a[k].dtype == b[k].dtype and a[k].shape == b[k].shape and a[k].tobytes() == b[k].tobytes()
        for k in a
    )


def test_bad_inputs_leave_the_state_unchanged():
    experiment, controller, measure = make_loop(outlier_ratio=5.0)
    rng = np.random.default_rng(0)
    q, t = run_steps(controller, experiment, measure, np.array([-0.5, 0.5]), 0.0, 300, rng)
    before = controller.state_dict()
    xd, xd_dot = experiment.trajectory.sample(t)
    x = measure(q)
    bad_calls = [
        (t, [np.nan, 0.1], x, xd, xd_dot),  # NaN joint position
        (t, [np.inf, 0.1], x, xd, xd_dot),  # infinite joint position
        (t - 0.1, q, x, xd, xd_dot),  # time going backwards
        (controller.last_t, q, x, xd, xd_dot),  # repeated time
        (np.nan, q, x, xd, xd_dot),  # non-finite time
        ("soon", q, x, xd, xd_dot),  # not a number
        (t, [0.1, 0.2, 0.3], x, xd, xd_dot),  # wrong q shape
        (t, q, [0.1, 0.2, 0.3], xd, xd_dot),  # wrong x shape
        (t, q, [np.inf, 0.0], xd, xd_dot),  # infinite measurement
        (t, q, x, [0.1], xd_dot),  # wrong desired shape
        (t, q, x, xd, [np.nan, 0.0]),  # non-finite desired velocity
    ]
    for args in bad_calls:
        with pytest.raises(InvalidArgument):
            controller.step(*args)
        assert states_equal(controller.state_dict(), before), args
    # and the controller still works afterwards
    controller.step(t, q, x, xd, xd_dot)


def test_missing_measurement_is_no_update_no_record_and_commands_from_prediction():
    experiment, controller, measure = make_loop()
    rng = np.random.default_rng(1)
    q, t = run_steps(controller, experiment, measure, np.array([-0.5, 0.5]), 0.0, 200, rng, 0)
    phi_before = controller.phi_hat.copy()
    stack_before = controller.stack.count
    window_before = len(controller.estimator.window_samples)
    xd, xd_dot = experiment.trajectory.sample(t)
    for missing in (None, [np.nan, 0.3]):
        tau = controller.step(t, q, missing, xd, xd_dot)
        t += 1e-3
        assert np.all(np.isfinite(tau))
        assert np.array_equal(controller.phi_hat, phi_before)
        assert controller.stack.count == stack_before
        assert len(controller.estimator.window_samples) == window_before
    # the command equals the one for a measurement equal to the model's prediction
    twin = AdaptiveController(
        controller.robot, controller.parameters, controller.task, controller.settings
    )
    twin.load_state_dict(controller.state_dict())
    kin = controller.regressor.evaluate(controller.configuration(q))
    x_hat = kin.Y @ controller.phi_hat + kin.c
    tau_missing = controller.step(t, q, None, xd, xd_dot)
    twin.phi_hat = controller.phi_hat.copy()
    e = xd - x_hat
    expected = np.linalg.solve(kin.jacobian(controller.phi_hat - twin.parameters.nominal), xd_dot)
    expected += np.linalg.solve(
        kin.jacobian(controller.phi_hat - twin.parameters.nominal), twin.control_gain * e
    )
    np.testing.assert_allclose(tau_missing, expected, rtol=1e-9, atol=1e-12)
    assert controller.missing_count == 3


def test_windows_longer_than_the_ratio_after_a_gap_are_not_recorded():
    experiment, controller, measure = make_loop()
    settings = controller.settings
    rng = np.random.default_rng(2)
    q, t = run_steps(controller, experiment, measure, np.array([-0.5, 0.5]), 0.0, 50, rng, 0)
    offered = controller.offered_count
    gap = 5 * settings.window
    t += gap  # a gap of 5 windows: the first window after it would span it
    xd, xd_dot = experiment.trajectory.sample(t)
    controller.step(t, q, measure(q), xd, xd_dot)
    assert controller.offered_count == offered
    q, t = run_steps(controller, experiment, measure, q, t + 1e-3, 40, rng, 0)
    assert controller.offered_count > offered, (
        "recording resumes once a full window has been measured after the gap"
    )
    t_end = controller.estimator.last_window_t
    length = t_end - min(s.t for s in controller.estimator.window_samples)
    assert length <= settings.max_window_ratio * settings.window


def glitched_run(outlier_ratio):
    """3 cm tracker glitches of 20 samples, the first while the stack is still filling; the
    initial estimate is 1 cm off (a calibration, not the paper's 40 cm start)."""
    experiment, _, measure = make_loop(outlier_ratio=outlier_ratio)
    experiment.phi_initial = np.array([0.61, 0.39])
    controller = experiment.controller()
    q, t = np.array([-0.5, 0.5]), 0.0
    glitch_times = []
    for k in range(2000):
        x = measure(q)
        if 370 <= k % 400 < 390:
            x = x + 0.03
            if k % 400 == 370:
                glitch_times.append(t)
        xd, xd_dot = experiment.trajectory.sample(t)
        tau = controller.step(t, q, x, xd, xd_dot)
        q = q + tau * 1e-3
        t += 1e-3
    stored = controller.stack.times[: controller.stack.count]
    window = controller.settings.window
    # a window [t_end - window, t_end] sees the glitch [tg, tg + 19 ms] if they overlap
    hits = [
        np.any((stored >= tg - 1e-9) & (stored - window <= tg + 0.019 + 1e-9))
        for tg in glitch_times
    ]
    return controller, hits


def test_outlier_gate_keeps_a_glitch_out_of_the_stack():
    ungated, hits = glitched_run(None)
    assert any(hits), "control: without the gate a glitch enters the filling stack"
    gated, hits = glitched_run(5.0)
    assert not any(hits)
    assert gated.gate.rejected >= 2 * len(hits)
    phi_true = np.array([0.6, 0.4])
    assert np.abs(gated.phi_hat - phi_true).max() < np.abs(ungated.phi_hat - phi_true).max()


@pytest.mark.parametrize("absolute_points", [False, True])
def test_save_and_restore_continue_bit_identically(tmp_path, absolute_points):
    steps = 1200
    experiment, a, measure = make_loop(outlier_ratio=5.0, absolute_points=absolute_points)
    q0 = np.array([-0.5, 0.5])
    qa, ta = run_steps(a, experiment, measure, q0, 0.0, steps, np.random.default_rng(4))

    _, b, _ = make_loop(outlier_ratio=5.0, absolute_points=absolute_points)
    rng = np.random.default_rng(4)
    qb, tb = run_steps(b, experiment, measure, q0, 0.0, steps // 2, rng)
    path = b.save(tmp_path / "state.npz")
    del b
    c = AdaptiveController.load(path, experiment.nominal, experiment.parameters, experiment.task)
    qc, tc = run_steps(c, experiment, measure, qb, tb, steps - steps // 2, rng)
    assert tc == ta
    assert np.array_equal(qc, qa)
    assert np.array_equal(c.phi_hat, a.phi_hat)
    assert states_equal(c.state_dict(), a.state_dict())
    assert c.stack.count > 0


def test_state_of_another_task_is_refused():
    experiment, a, _ = make_loop()
    state = a.state_dict()
    state["joints"] = np.array(["joint2", "joint1"])
    with pytest.raises(InvalidArgument, match="joints differs"):
        a.load_state_dict(state)


def test_recording_reads_back_with_missing_samples_as_nan(tmp_path):
    experiment, controller, measure = make_loop()
    task = experiment.task
    rng = np.random.default_rng(5)
    with LogWriter(tmp_path / "log.csv", task.joints, task.axes) as writer:
        run_steps(
            controller, experiment, measure, np.array([-0.5, 0.5]), 0.0, 300, rng, 0.1, writer
        )
    log = read_log(tmp_path / "log.csv", joints=("joint1", "joint2"))
    assert len(log) == 300
    assert log.axes == ("x", "y")
    assert (~log.measured).sum() == controller.missing_count > 0
    assert np.all(np.diff(log.t) > 0)


def test_a_killed_recording_reads_back_up_to_the_last_flushed_sample(tmp_path):
    log_path = tmp_path / "killed.csv"
    progress = tmp_path / "progress"
    script = textwrap.dedent(
        f"""
        import sys, time
        import numpy as np
        sys.path.insert(0, {str(SRC)!r})
        from adaptkin.io.logs import LogWriter
        from adaptkin.sim.presets import paper_experiment
        e = paper_experiment()
        c = e.controller()
        writer = LogWriter({str(log_path)!r}, e.task.joints, e.task.axes)
        q, t = np.array([-0.5, 0.5]), 0.0
        k = 0
        while True:
            xd, xd_dot = e.trajectory.sample(t)
            tau = c.step(t, q, xd + 1e-3, xd, xd_dot)
            writer.append(t, q, xd + 1e-3)
            q = q + tau * 1e-3
            t += 1e-3
            k += 1
            if k == 200:
                open({str(progress)!r}, "w").close()
            if k > 200:
                time.sleep(0.0005)
        """
    )
    process = subprocess.Popen([sys.executable, "-c", script])
    try:
        deadline = time.monotonic() + 60
        while not progress.exists():
            assert process.poll() is None, "recording process died"
            assert time.monotonic() < deadline, "recording did not start"
            time.sleep(0.05)
        time.sleep(0.2)
        os.kill(process.pid, signal.SIGKILL)
        process.wait()
    finally:
        if process.poll() is None:
            process.kill()
    text = log_path.read_text()
    complete = text if text.endswith("\n") else text[: text.rfind("\n") + 1]
    (tmp_path / "complete.csv").write_text(complete)
    log = read_log(tmp_path / "complete.csv", joints=("joint1", "joint2"))
    assert len(log) >= 200
    assert np.all(log.measured)
    np.testing.assert_allclose(np.diff(log.t), 1e-3, rtol=1e-6)


def test_no_step_offers_the_stack_more_than_one_point():
    """Windows and absolute points are offered on different samples (the step's p99)."""
    experiment, controller, measure = make_loop(absolute_points=True)
    per_step = []  # points offered by each step
    q, t = np.array([-0.5, 0.5]), 0.0
    rng = np.random.default_rng(0)
    for _ in range(500):
        before = controller.offered_count
        q, t = run_steps(controller, experiment, measure, q, t, 1, rng, 0)
        per_step.append(controller.offered_count - before)
    assert sum(per_step) > 60  # windows and absolute points both arrive
    assert max(per_step) == 1


def test_a_10_khz_loop_grows_the_window_ring_without_changing_the_run():
    """100 samples per 10 ms window overflow the ring's first 32 rows: the step asks for a
    larger ring and is redone, giving what a controller with a large ring from the start gives."""
    runs = []
    for pre_grow in (False, True):
        experiment, controller, measure = make_loop()
        if pre_grow:
            for _ in range(3):
                controller.grow_window_ring()  # 256 rows: never full in this run
        rows_before = controller.estimator.arrays.ring.shape[0]
        q, t = np.array([-0.5, 0.5]), 0.0
        for _ in range(3000):
            xd, xd_dot = experiment.trajectory.sample(t)
            tau = controller.step(t, q, measure(q), xd, xd_dot)
            q = q + tau * 1e-4
            t += 1e-4
        runs.append((controller, rows_before))
    (grown, rows_grown), (large, _) = runs
    assert grown.estimator.arrays.ring.shape[0] > rows_grown  # it had to grow during the run
    assert large.estimator.arrays.ring.shape[0] == 256
    assert grown.stack.count > 0
    assert np.array_equal(grown.phi_hat, large.phi_hat)
    assert states_equal(grown.state_dict(), large.state_dict())
