"""The compiled kernels (adaptkin._kernels) give the results of the plain computations.

Linear algebra against numpy / Pinocchio; the window ring and the residual gate against
reference copies of the deque implementations they replaced (commit 60a89c0); one controller
step against the equations of :mod:`adaptkin.control.controller` written with the public functions;
the
history stack's kept bound vector and its restore.
"""

from __future__ import annotations

import dataclasses
from collections import deque

import numpy as np
import pinocchio as pin
import pytest

from adaptkin._kernels import linalg
from adaptkin.arms.cases import build_case
from adaptkin.control.controller import AdaptiveController
from adaptkin.control.law import damped_solve, orientation_error
from adaptkin.estimation.history_stack import HistoryStack
from adaptkin.estimation.laws import project, update_law_step
from adaptkin.estimation.robust import GateSettings, ResidualGate
from adaptkin.estimation.windows import RING_ROWS, WindowBuffer
from adaptkin.sim.experiment import Experiment
from adaptkin.sim.presets import paper_experiment


# ------------------------------------------------------------------------------- linalg
def well_conditioned(rng: np.random.Generator, n: int) -> np.ndarray:
    """A random (n, n) matrix with singular values in [1, 10]."""
    U, _ = np.linalg.qr(rng.normal(size=(n, n)))
    V, _ = np.linalg.qr(rng.normal(size=(n, n)))
    return U @ np.diag(rng.uniform(1.0, 10.0, n)) @ V.T


def test_lu_solve_and_inverse_equal_numpy_on_well_conditioned_matrices():
    rng = np.random.default_rng(10)
    for n in range(1, 16):
        for _ in range(3):
            A, b = well_conditioned(rng, n), rng.normal(size=n)
            LU, pivots, out = np.empty((n, n)), np.empty(n, dtype=np.int64), np.empty(n)
            assert linalg.lu_solve(A, b, LU, pivots, out)
            np.testing.assert_allclose(out, np.linalg.solve(A, b), rtol=1e-10, atol=1e-13)
            inverse, column = np.empty((n, n)), np.empty(n)
            assert linalg.lu_inverse(A, LU, pivots, column, inverse)
            np.testing.assert_allclose(inverse, np.linalg.inv(A), rtol=1e-10, atol=1e-13)


def test_lu_solve_reports_an_exactly_singular_matrix():
    rng = np.random.default_rng(11)
    for n in range(1, 8):
        A = rng.normal(size=(n, n))
        A[:, rng.integers(n)] = 0.0  # a zero column
        LU, pivots, out = np.empty((n, n)), np.empty(n, dtype=np.int64), np.empty(n)
        assert not linalg.lu_solve(A, rng.normal(size=n), LU, pivots, out)
        assert not linalg.lu_inverse(A, LU, pivots, np.empty(n), np.empty((n, n)))


def test_cholesky_equals_numpy_and_fails_exactly_off_positive_definite():
    rng = np.random.default_rng(12)
    for n in range(1, 16):
        G = rng.normal(size=(n + 3, n))
        A = G.T @ G + 0.1 * np.eye(n)
        L = np.zeros((n, n))
        assert linalg.cholesky(A, L)
        np.testing.assert_allclose(np.tril(L), np.linalg.cholesky(A), rtol=1e-10, atol=1e-13)
        b, out = rng.normal(size=n), np.empty(n)
        linalg.cholesky_solve(L, b, out)
        np.testing.assert_allclose(out, np.linalg.solve(A, b), rtol=1e-9, atol=1e-12)
        aliased = b.copy()  # out may alias b
        linalg.cholesky_solve(L, aliased, aliased)
        np.testing.assert_array_equal(aliased, out)
        # indefinite: one negative eigenvalue
        Q, _ = np.linalg.qr(rng.normal(size=(n, n)))
        values = rng.uniform(0.5, 2.0, n)
        values[rng.integers(n)] = -0.3
        assert not linalg.cholesky((Q * values) @ Q.T, np.zeros((n, n)))
        with_nan = A.copy()
        with_nan[n - 1, n - 1] = np.nan
        assert not linalg.cholesky(with_nan, np.zeros((n, n)))
        assert not linalg.cholesky(np.zeros((n, n)), np.zeros((n, n)))  # semi-definite


def numpy_sigma_min(A: np.ndarray) -> float:
    return float(np.linalg.svd(A, compute_uv=False)[-1])


def test_smallest_singular_value_cold_equals_numpy_svd_incl_rank_deficient_and_nan():
    rng = np.random.default_rng(13)
    for n in range(1, 7):
        work = np.empty((n, n))
        for _ in range(20):
            A = rng.normal(size=(n, n))
            expected = numpy_sigma_min(A)
            assert np.isclose(linalg.smallest_singular_value(A, work), expected, rtol=1e-10)
        # rank deficient: the last column a combination of the others (or zero for n = 1)
        A = rng.normal(size=(n, n))
        A[:, -1] = A[:, :-1] @ rng.normal(size=n - 1) if n > 1 else 0.0
        sigma = linalg.smallest_singular_value(A, work)
        assert abs(sigma - numpy_sigma_min(A)) <= 1e-13 * max(np.linalg.norm(A, 2), 1.0)
        for bad in (np.nan, np.inf):
            A[0, 0] = bad
            assert np.isnan(linalg.smallest_singular_value(A, work))


def test_lu_factor_apply_and_the_inverse_frobenius_bound_on_sigma_min():
    rng = np.random.default_rng(14)
    for n in range(1, 8):
        A = rng.normal(size=(n, n)) + 2 * np.eye(n)
        b = rng.normal(size=n)
        LU, pivots, out, column = (
            np.empty((n, n)),
            np.empty(n, dtype=np.int64),
            np.empty(n),
            np.empty(n),
        )
        assert linalg.lu_factor(A, LU, pivots)
        linalg.lu_apply(LU, pivots, b, out)
        np.testing.assert_allclose(out, np.linalg.solve(A, b), rtol=1e-10, atol=1e-12)
        inverse = np.linalg.inv(A)
        frobenius2 = linalg.inverse_frobenius2(LU, pivots, column)
        assert np.isclose(frobenius2, (inverse**2).sum(), rtol=1e-10)
        # the certified bound: sigma_min >= 1 / ||A^-1||_F
        assert numpy_sigma_min(A) >= 1 / np.sqrt(frobenius2) * (1 - 1e-12)
    singular = np.ones((3, 3))
    assert not linalg.lu_factor(singular, np.empty((3, 3)), np.empty(3, dtype=np.int64))


def log3_cases(rng: np.random.Generator) -> list[np.ndarray]:
    """Rotation vectors: random ones, |w| within 1e-9 of 0, and |w| = pi - eps (eps up to
    1e-6) about random axes and the coordinate axes of either sign."""
    cases = [rng.normal(size=3) * rng.uniform(0.0, 1.0) for _ in range(200)]
    axes = [a / np.linalg.norm(a) for a in rng.normal(size=(60, 3))]
    axes += [s * e for e in np.eye(3) for s in (1.0, -1.0)]
    axes += [np.array([s1, s2, 0.0]) / np.sqrt(2) for s1 in (1, -1) for s2 in (1, -1)]
    for axis in axes:
        cases.append(axis * rng.uniform(0.0, 1e-9))
        cases.append(axis * (np.pi - 10.0 ** rng.uniform(-12, -6)))
        cases.append(axis * np.arccos(-0.99) * (1 + rng.uniform(-1e-9, 1e-9)))  # the switch
        cases.append(axis * rng.uniform(2.5, np.pi))
    return cases


def test_log3_equals_pinocchio_near_zero_and_near_pi():
    rng = np.random.default_rng(15)
    out = np.empty(3)
    for w in log3_cases(rng):
        M = pin.exp3(w)
        linalg.log3(M, out)
        np.testing.assert_allclose(out, pin.log3(M), atol=1e-9, err_msg=str(w))
        np.testing.assert_allclose(pin.exp3(out), M, atol=1e-12)
        assert np.linalg.norm(out) <= np.pi + 1e-12


def test_the_compiled_rotation_error_is_the_orientation_error_of_tracking_error_4():
    rng = np.random.default_rng(16)
    out, M = np.empty(3), np.empty((3, 3))
    for _ in range(50):
        R, R_d = pin.exp3(rng.normal(0, 1.5, 3)), pin.exp3(rng.normal(0, 1.5, 3))
        linalg.rotation_error(R_d, R, M, out)
        np.testing.assert_allclose(out, orientation_error(R, R_d), atol=1e-12)


# -------------------------------------------------------------------- window ring
class OldSample:
    """The deque buffer's sample (commit 60a89c0)."""

    def __init__(self, t: float, x_net: np.ndarray, Y: np.ndarray) -> None:
        self.t, self.x_net, self.Y = t, x_net, Y


class OldWindowBuffer:
    """Reference: the deque WindowBuffer of commit 60a89c0 (adaptkin/windows.py)."""

    TIME_TOLERANCE = 1e-12

    def __init__(self, window: float, record_interval: float, max_window_ratio: float) -> None:
        self.window = float(window)
        self.record_interval = float(record_interval)
        self.max_window_ratio = float(max_window_ratio)
        self.samples: deque[OldSample] = deque()
        self.last_record_t = -np.inf

    def push(self, t: float, x_net: np.ndarray, Y: np.ndarray) -> tuple | None:
        samples = self.samples
        end = OldSample(t, x_net, Y)
        samples.append(end)
        cutoff = t - self.window + self.TIME_TOLERANCE
        while len(samples) > 2 and samples[1].t <= cutoff:
            samples.popleft()
        start = samples[0]
        if (
            start.t > cutoff
            or t - self.last_record_t < self.record_interval - self.TIME_TOLERANCE
            or t - start.t > self.max_window_ratio * self.window
        ):
            return None
        self.last_record_t = t
        return start, end


def irregular_times(rng: np.random.Generator, rate: float, duration: float) -> np.ndarray:
    """Sample times at about ``rate`` with jitter, a few gaps and bursts of short steps."""
    dt = 1.0 / rate
    steps = dt * rng.uniform(0.3, 1.7, int(duration * rate))
    steps[rng.random(steps.size) < 0.01] *= rng.uniform(5, 60)  # gaps (some > 3 windows)
    steps[rng.random(steps.size) < 0.05] = 1e-13  # bursts within the time tolerance
    return np.cumsum(steps)


@pytest.mark.parametrize(
    ("rate", "window", "record_interval", "duration"),
    [(1000.0, 0.01, 0.01, 1.0), (1000.0, 0.005, 0.0, 0.5), (20000.0, 0.01, 0.002, 0.12)],
)
def test_window_ring_forms_the_windows_of_the_old_deque_buffer(
    rate, window, record_interval, duration
):
    rng = np.random.default_rng(int(rate + 1e4 * window))
    m, p = 3, 4
    new = WindowBuffer(window, record_interval, 3.0)
    old = OldWindowBuffer(window, record_interval, 3.0)
    due_count = 0
    for t in irregular_times(rng, rate, duration):
        x_net, Y = rng.normal(size=m), rng.normal(size=(m, p))
        got, expected = new.push(t, x_net, Y), old.push(t, x_net, Y)
        assert (got is None) == (expected is None), t
        assert len(new) == len(old.samples)
        assert new.last_record_t == old.last_record_t
        if got is None:
            continue
        due_count += 1
        for sample, reference in zip(got, expected, strict=True):
            assert sample.t == reference.t
            np.testing.assert_array_equal(sample.x_net, reference.x_net)
            np.testing.assert_array_equal(sample.Y, reference.Y)
    assert due_count > 10
    kept = new.samples
    assert [s.t for s in kept] == [s.t for s in old.samples]
    for sample, reference in zip(kept, old.samples, strict=True):
        np.testing.assert_array_equal(sample.Y, reference.Y)
    if rate * window > RING_ROWS:  # 200 samples per window: the ring had to grow
        assert new.ring.shape[0] > RING_ROWS


# -------------------------------------------------------------------- residual gate
class OldResidualGate:
    """Reference: the deque ResidualGate of commit 60a89c0 (adaptkin/robust.py)."""

    def __init__(self, settings: GateSettings) -> None:
        self.settings = settings
        self.residuals: deque[float] = deque(maxlen=settings.memory)
        self.seen = 0
        self.rejected = 0

    def accept(self, residual: float) -> bool:
        s = self.settings
        scale = max(float(np.median(self.residuals)), s.floor) if self.residuals else np.inf
        self.seen += 1
        ok = self.seen > s.warmup and residual <= s.ratio * scale
        self.residuals.append(float(residual))
        if self.seen > s.warmup and not ok:
            self.rejected += 1
        return ok

    def state(self) -> dict[str, np.ndarray]:
        return {
            "residuals": np.array(self.residuals, dtype=float),
            "counts": np.array([self.seen, self.rejected], dtype=np.int64),
        }

    def load(self, state: dict[str, np.ndarray]) -> None:
        self.residuals = deque((float(v) for v in state["residuals"]), maxlen=self.settings.memory)
        self.seen, self.rejected = (int(v) for v in state["counts"])


def gate_residuals(rng: np.random.Generator, count: int) -> np.ndarray:
    """Decaying residuals [m] with noise, outliers and exact floor-level values."""
    k = np.arange(count)
    residuals = (1e-3 * np.exp(-k / 80.0) + 1e-6) * rng.uniform(0.5, 1.5, count)
    outliers = rng.random(count) < 0.08
    residuals[outliers] *= rng.uniform(3.0, 1e3, outliers.sum())
    residuals[rng.random(count) < 0.03] = 0.0
    return residuals


@pytest.mark.parametrize("memory", [1, 7, 50])
def test_residual_gate_decides_as_the_old_deque_gate_and_round_trips_its_state(memory):
    rng = np.random.default_rng(20 + memory)
    settings = GateSettings(ratio=4.0, memory=memory, warmup=5, floor=1e-7)
    new, old = ResidualGate(settings), OldResidualGate(settings)
    residuals = gate_residuals(rng, 400)
    decisions = []
    for k, residual in enumerate(residuals[:250]):
        decision = new.accept(residual)
        assert decision == old.accept(residual), k
        decisions.append(decision)
        assert (new.seen, new.rejected) == (old.seen, old.rejected)
        np.testing.assert_array_equal(new.residuals, np.array(old.residuals))
    assert any(decisions) and not all(decisions[settings.warmup :]) and new.rejected > 0
    # state round trip: a fresh gate loaded from the state (and the old gate loaded from the
    # new one's state) continue with the same decisions
    state = new.state()
    twin, old_twin = ResidualGate(settings), OldResidualGate(settings)
    twin.load(state)
    old_twin.load(state)
    np.testing.assert_array_equal(twin.residuals, new.residuals)
    for residual in residuals[250:]:
        decision = new.accept(residual)
        assert twin.accept(residual) == decision == old_twin.accept(residual)
        assert (twin.seen, twin.rejected) == (new.seen, new.rejected)
        np.testing.assert_array_equal(twin.residuals, new.residuals)
    np.testing.assert_array_equal(twin.residuals, np.array(old_twin.residuals))


# ----------------------------------------------------------------------- history stack
def test_stack_keeps_the_eigenvector_of_lambda_min_through_swaps_and_restores_bit_for_bit():
    rng = np.random.default_rng(30)
    m, p, capacity = 3, 5, 8
    stack = HistoryStack(capacity, p, m, min_excitation=1e-3)
    scales = rng.uniform(0.2, 3.0, p)  # unequal excitation of the parameters
    swaps = 0
    for k in range(400):
        W = rng.normal(size=(m, p)) * scales * rng.uniform(0.05, 1.0)
        stored = stack.consider(W, W @ np.ones(p) + rng.normal(0, 1e-3, m), t=float(k))
        swaps += stored and k >= capacity
        if not stack.full:  # (S is singular while fewer than p points are stored)
            continue
        v, rho, lam = stack._v, stack._sf[1], stack.lambda_min
        assert abs(np.linalg.norm(v) - 1.0) < 1e-12
        assert abs(rho - lam) <= 1e-9 * abs(lam), k
        assert np.isclose(lam, np.linalg.eigvalsh(stack.S)[0], rtol=1e-10)
    assert stack.full and swaps > 10
    twin = HistoryStack(capacity, p, m, min_excitation=1e-3)
    twin.restore(stack.W.copy(), stack.X.copy(), stack.times.copy(), stack.count)
    np.testing.assert_array_equal(twin.S, stack.S)
    np.testing.assert_array_equal(twin.b, stack.b)
    assert np.isclose(twin.lambda_min, stack.lambda_min, rtol=1e-10)
    assert abs(twin._sf[1] - twin.lambda_min) <= 1e-9 * abs(twin.lambda_min)
    # the restored stack then makes the same choices
    for k in range(50):
        W = rng.normal(size=(m, p)) * scales
        X = rng.normal(size=m)
        assert twin.consider(W, X, float(k)) == stack.consider(W, X, float(k))
        np.testing.assert_array_equal(twin.W, stack.W)


# -------------------------------------------------------------------- controller step
class Loop:
    """Drives an experiment's controller as :meth:`Experiment.run` does, one step at a time,
    and checks steps against the controller's equations written with the public functions."""

    def __init__(self, experiment: Experiment) -> None:
        self.experiment = experiment
        self.controller: AdaptiveController = experiment.controller()
        self.model = experiment.true_robot.model
        self.data = self.model.createData()
        self.dt = 1.0 / experiment.rate
        task = experiment.task
        self.rows = np.array(task.rows)
        self.position_rows = np.flatnonzero(self.rows < 3)
        self.orientation_rows = np.flatnonzero(self.rows >= 3)
        self.q = task.configuration(experiment.q0)
        self.v = np.zeros(self.model.nv)
        self.k = 0

    def measure(self) -> tuple[float, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(t, x, xd, xd_dot, R)`` of the true arm at the current step."""
        t = self.k * self.dt
        pin.forwardKinematics(self.model, self.data, self.q)
        pose = pin.updateFramePlacement(self.model, self.data, self.experiment.true_frame_id)
        x = np.zeros(len(self.rows))
        x[self.position_rows] = pose.translation[self.rows[self.position_rows]]
        xd, xd_dot = self.experiment.trajectory.sample(t)
        return t, x, np.asarray(xd, float), np.asarray(xd_dot, float), pose.rotation.copy()

    def step(self, check: bool = False, missing: bool = False) -> bool:
        """One control period; with ``check``, compare it with the reference equations.
        Returns whether the step offered a point to the stack."""
        c = self.controller
        t, x, xd, xd_dot, R = self.measure()
        R_d = None
        args: tuple = ()
        if self.orientation_rows.size:
            R_d = self.experiment.trajectory.rotation(t)  # type: ignore[attr-defined]
            args = (R, R_d)
        before = {
            "phi": c.phi_hat,
            "W": c.estimator.arrays.tracking_W.copy(),
            "e": c.estimator.arrays.tracking_e.copy(),
            "t_last": c.estimator.last_update_t,
            "offers": c.offered_count,
            "S": c.stack.S.copy(),
            "b": c.stack.b.copy(),
        }
        tau = c.step(t, self.q, None if missing else x, xd, xd_dot, *args)
        offered = c.offered_count != before["offers"]
        if check:
            if not offered:  # no offer: the update used the S and b of before the step
                np.testing.assert_array_equal(c.stack.S, before["S"])
                np.testing.assert_array_equal(c.stack.b, before["b"])
            self.check(t, x, xd, xd_dot, R, R_d, before, tau, missing)
        self.v[list(self.experiment.task.v_indices)] = tau
        self.q = pin.integrate(self.model, self.q, self.v * self.dt)
        self.k += 1
        return offered

    def check(self, t, x, xd, xd_dot, R, R_d, before, tau, missing) -> None:
        c = self.controller
        s = c.settings
        phi = c.phi_hat
        if missing:
            np.testing.assert_array_equal(phi, before["phi"])
        else:
            assert before["t_last"] is not None
            # the sample's point is offered before the update: S and b after the step (on a
            # step without an offer, those before it)
            expected_phi = project(
                update_law_step(
                    before["phi"], t - before["t_last"], c.adaptation_gain, before["W"],
                    before["e"], s.learning_gain, c.stack.S, c.stack.b,
                ),
                c.lower,
                c.upper,
            )  # fmt: skip
            np.testing.assert_allclose(phi, expected_phi, rtol=1e-9, atol=1e-15)
        kin = c.regressor.evaluate(c.configuration(self.q))
        measured = kin.Y @ phi + kin.c if missing else x
        e = xd - measured
        if self.orientation_rows.size:
            e_R = orientation_error(R, R_d)
            e[self.orientation_rows] = e_R[self.rows[self.orientation_rows] - 3]
        Jhat = kin.jacobian(phi - c.parameters.nominal)
        expected_tau, sigma = damped_solve(
            Jhat, xd_dot + c.control_gain * e, s.singular_threshold, s.max_damping
        )
        np.testing.assert_allclose(tau, expected_tau, rtol=1e-9, atol=1e-12)
        assert np.isclose(c.last_sigma_min, sigma, rtol=1e-10)
        if not missing:
            np.testing.assert_allclose(c.last_error, e, rtol=1e-12, atol=1e-15)


def check_steps(experiment: Experiment, warmup_steps: int, quiet_steps: int) -> Loop:
    """Run ``warmup_steps``, then check ``quiet_steps`` steps without a stack offer, the steps
    with an offer among them (at least two), and a missing measurement followed by a measured
    step."""
    loop = Loop(experiment)
    for _ in range(warmup_steps):
        loop.step()
    assert loop.controller.stack.count > 0 and np.abs(loop.controller.stack.S).max() > 0
    quiet = offering = 0
    while quiet < quiet_steps or offering < 2:
        offered = loop.step(check=True)
        quiet += not offered
        offering += offered
    assert not np.array_equal(loop.controller.phi_hat, loop.controller.phi_initial)
    loop.step(check=True, missing=True)
    assert loop.controller.missing_count == 1
    loop.step(check=True)  # steps the learning term over two periods, without tracking term
    return loop


@pytest.mark.parametrize("case", ["ur5_pose6", "ur5_pose6_stack"])
def test_a_ur5_pose_step_is_the_update_law_projection_and_damped_control_law(case):
    experiment = build_case(case, duration=1.0).experiment
    sums = experiment.settings.information == "sum"  # offers every sample: no quiet step
    loop = check_steps(experiment, warmup_steps=150, quiet_steps=0 if sums else 5)
    assert loop.orientation_rows.size == 3


@pytest.mark.parametrize("constrained", [False, True])
def test_a_paper_2link_step_is_the_update_law_projection_and_damped_control_law(constrained):
    experiment = paper_experiment(duration=1.0)
    if constrained:  # the projection and the damped inverse active at every checked step
        experiment.settings = dataclasses.replace(
            experiment.settings, bounds=((0.05, 0.05), (0.21, 0.21)), singular_threshold=1.0
        )
    loop = check_steps(experiment, warmup_steps=150, quiet_steps=5)
    assert loop.orientation_rows.size == 0
    controller = loop.controller
    if constrained:
        np.testing.assert_array_equal(controller.phi_hat, controller.upper)
        assert controller.last_sigma_min < controller.settings.singular_threshold
