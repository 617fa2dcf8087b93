r"""Accuracy study: the online estimate against batch least squares on the same measurements.

For each arm case of :mod:`adaptkin.arms.cases` and each noise level, seeded runs of
:func:`adaptkin.arms.setup.arm_experiment` (true arm perturbed by 5 mm per parameter, the base
parameters estimated) give the online estimate ``beta_online = phihat(T)``. On the *same*
measurements (every sample's joint positions and noisy frame position of the run), batch least
squares on the absolute positions,

.. math::  x_k - x_{nominal}(q_k) = Y(q_k)\, (\beta - \beta_0) + \varepsilon_k ,

solved by :func:`position_fit` (:func:`adaptkin.calibration.batch.subspace_fit`, no rejection),
gives ``beta_batch``. With Gaussian noise this is the efficient estimator of the linear model, so
``online / batch`` says how close the online method gets to what the data allow.

Figures per run: the identifiable-parameter error ``max |beta - beta_true|`` [m], the held-out
position RMS [m] over seeded configurations not in the run
(:data:`adaptkin.calibration.validation.HELD_OUT_SEED`), and for the online estimate the time
after which its held-out RMS stays below :data:`WITHIN` (0.1 mm). The held-out error of any
``beta`` is exact and cheap because the model is linear in it: ``x_model(q) = Y(q) beta + c(q)``
(:mod:`adaptkin.model.regressor`).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import numpy as np

from adaptkin.arms.cases import arm_setup
from adaptkin.arms.held_out import HeldOut, held_out  # noqa: F401 (HeldOut: re-exported)
from adaptkin.arms.held_out import time_within as _time_within
from adaptkin.arms.setup import ArmSetup
from adaptkin.calibration.batch import subspace_fit
from adaptkin.control.controller import ControllerSettings
from adaptkin.exceptions import InvalidArgument
from adaptkin.model.regressor import KinematicRegressor
from adaptkin.sim.run_result import RunResult

#: Measurement noise levels [m] (standard deviation per position axis).
NOISE_LEVELS = (0.0, 0.05e-3, 0.1e-3, 0.5e-3)
#: Arm cases studied (names of :data:`adaptkin.arms.cases.CASES`).
ACCURACY_CASES = ("ur5_pose6", "panda_pos3")
#: Held-out position RMS [m] that "within" refers to.
WITHIN = 1e-4

#: Online estimators compared, as changes to :data:`adaptkin.arms.setup.ARM_STACK_SETTINGS`: the
#: history stack (N = 30, a window and an absolute point every 10 ms), a larger stack, and the
#: information sum with every sample offered
#: (:class:`adaptkin.estimation.history_stack.InformationSum`),
#: which is :data:`adaptkin.arms.setup.ARM_SETTINGS`, the default for arms.
ESTIMATORS: dict[str, dict[str, Any]] = {
    "stack": {},
    "stack200": {"stack_size": 200},
    "sum": {"information": "sum", "record_interval": 0.0},
}


def position_fit(setup: ArmSetup, Q: np.ndarray, X: np.ndarray) -> np.ndarray:
    """Batch least squares on measured positions, ``X_k - x_nominal(q_k) = Y(q_k) dbeta``.

    Solved by :func:`adaptkin.calibration.batch.subspace_fit` without rejection.

    Args:
        setup: The arm setup (nominal robot, estimated base parameters, task).
        Q: Configurations (K, nq) [rad, m].
        X: Measured positions (K, m_p) [m] on the task's position axes.

    Returns:
        The estimate ``beta`` (p,) [m].
    """
    task = setup.task
    regressor = KinematicRegressor(setup.nominal, setup.parameters, task)
    rows = [k for k, r in enumerate(task.rows) if r < 3]
    A, y = [], []
    for q, x in zip(Q, X, strict=True):
        kin = regressor.evaluate(q)
        A.append(kin.Y[rows])
        y.append(x - kin.x_nominal[rows])
    phi0 = setup.parameters.nominal
    fit = subspace_fit(
        np.concatenate(A), np.concatenate(y), phi0, group=len(rows), rcond=1e-10, threshold=1e9
    )
    return fit.phi


def batch_estimate(setup: ArmSetup, result: RunResult) -> tuple[np.ndarray, float]:
    """Batch least squares (:func:`position_fit`) on every measured position of the run;
    ``(beta, seconds)``.

    The seconds count the regressor evaluations and the solve (what a batch tool must do).
    """
    start = time.perf_counter()
    rows = [k for k, r in enumerate(setup.task.rows) if r < 3]
    beta = position_fit(setup, result.q, result.x[:, rows])
    return beta, time.perf_counter() - start


def time_within(t: np.ndarray, rms: np.ndarray, level: float = WITHIN) -> float:
    """First time [s] after which ``rms`` stays at or below ``level`` (NaN if it never does);
    :func:`adaptkin.arms.held_out.time_within` with the default level :data:`WITHIN`."""
    return _time_within(t, rms, level)


def estimator_settings(estimator: str) -> ControllerSettings:
    """Controller settings of an estimator of :data:`ESTIMATORS` (from the arms' defaults)."""
    from dataclasses import replace

    from adaptkin.arms.setup import ARM_STACK_SETTINGS

    if estimator not in ESTIMATORS:
        raise InvalidArgument(
            "estimator", f"unknown estimator {estimator!r}; valid: {', '.join(ESTIMATORS)}"
        )
    return replace(ARM_STACK_SETTINGS, **ESTIMATORS[estimator])


def accuracy_run(
    name: str,
    noise_std: float,
    seed: int,
    duration: float,
    rate: float = 1000.0,
    estimator: str = "stack",
    excitation: str = "default",
) -> dict[str, Any]:
    """One seeded run of case ``name``: online and batch errors, held-out RMS, time within.

    ``excitation`` is one of :data:`adaptkin.arms.excitations.EXCITATIONS`; the designed and
    active ones keep the default's per-joint peak velocity and acceleration (equal limits).
    """
    setup = arm_setup(
        name, estimator_settings(estimator), duration, rate, noise_std, seed, excitation
    )
    start = time.perf_counter()
    result = setup.run()
    online_seconds = time.perf_counter() - start
    beta_true = setup.beta_true
    beta_online = result.phi_hat[-1]
    beta_batch, batch_seconds = batch_estimate(setup, result)
    scorer = held_out(setup, seed=seed)
    grid = np.arange(0, result.t.size, max(1, int(round(0.05 * rate))))
    rms_online = scorer.rms(result.phi_hat[grid])
    row: dict[str, Any] = {
        "case": name,
        "noise_mm": noise_std * 1e3,
        "seed": seed,
        "duration_s": duration,
        "n_params": len(setup.parameters),
        "estimator": estimator,
        "excitation": excitation,
        "param_error_online_m": float(np.abs(beta_online - beta_true).max()),
        "param_error_batch_m": float(np.abs(beta_batch - beta_true).max()),
        "heldout_rms_online_mm": float(scorer.rms(beta_online)) * 1e3,
        "heldout_rms_batch_mm": float(scorer.rms(beta_batch)) * 1e3,
        "heldout_rms_nominal_mm": float(scorer.rms(setup.parameters.nominal)) * 1e3,
        "heldout_rms_truth_mm": float(scorer.rms(beta_true)) * 1e3,
        "time_within_0.1mm_s": time_within(result.t[grid], rms_online),
        # the largest position tracking error once the start's transient is over (t >= 2 s)
        "tracking_error_max_after_2s_mm": float(
            np.linalg.norm(result.e[result.t >= 2.0][:, setup.task.position_rows], axis=1).max()
        )
        * 1e3
        if duration > 2.0
        else float("nan"),
        "sigma_min_jhat_min": float(np.nanmin(result.sigma_min)),
        "online_run_wall_s": online_seconds,
        "batch_wall_s": batch_seconds,
    }
    row["param_error_ratio"] = row["param_error_online_m"] / max(row["param_error_batch_m"], 1e-300)
    row["heldout_rms_ratio"] = row["heldout_rms_online_mm"] / max(
        row["heldout_rms_batch_mm"], 1e-300
    )
    return row


def accuracy_study(
    cases: tuple[str, ...] = ACCURACY_CASES,
    noise_levels: tuple[float, ...] = NOISE_LEVELS,
    seeds: tuple[int, ...] = (0, 1, 2),
    duration: float = 10.0,
    rate: float = 1000.0,
    estimators: tuple[str, ...] = ("stack", "sum"),
    excitations: tuple[str, ...] = ("default",),
    progress: Callable[[str], None] | None = None,
    online_parameters: str = "identifiable",
) -> list[dict[str, Any]]:
    """Every (case, estimator, excitation, noise, seed) run of :func:`accuracy_run`; a
    full-model case (``ur5_full``) runs
    :func:`adaptkin.apps.accuracy_geometric.geometric_accuracy_run` (information sum only,
    ``online_parameters`` as :func:`adaptkin.arms.geometric_setup.geometric_arm_experiment`'s).
    ``progress`` is told each run (``"3/24 ur5_pose6 sum default noise 0.10 mm seed 0"``) before
    it starts."""
    from adaptkin.arms.excitations import EXCITATIONS

    for estimator in estimators:
        estimator_settings(estimator)  # fail before running anything
    for excitation in excitations:
        if excitation not in EXCITATIONS:
            raise InvalidArgument(
                "excitation", f"unknown excitation {excitation!r}; valid: {', '.join(EXCITATIONS)}"
            )
    from adaptkin.apps.accuracy_geometric import geometric_accuracy_run
    from adaptkin.arms.cases import GEOMETRIC_CASES

    runs = [
        (name, estimator, excitation, noise, seed)
        for name in cases
        # the full model: its own estimator, the sum
        for estimator in (("sum",) if name in GEOMETRIC_CASES else estimators)
        for excitation in excitations
        for noise in noise_levels
        for seed in seeds
    ]
    rows = []
    for k, (name, estimator, excitation, noise, seed) in enumerate(runs, start=1):
        if progress is not None:
            progress(
                f"{k}/{len(runs)} {name} {estimator} {excitation} noise {noise * 1e3:.2f} mm "
                f"seed {seed}"
            )
        if name in GEOMETRIC_CASES:
            rows.append(geometric_accuracy_run(
                name, noise, seed, duration, rate, excitation, online_parameters
            ))  # fmt: skip
        else:
            rows.append(accuracy_run(name, noise, seed, duration, rate, estimator, excitation))
    return rows


def summarise(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Medians over seeds per (case, noise): errors, ratios, time within 0.1 mm."""

    def group_key(r: dict[str, Any]) -> tuple[str, str, str, float]:
        return r["case"], r["estimator"], r.get("excitation", "default"), r["noise_mm"]

    out = []
    for case, estimator, excitation, noise in sorted({group_key(r) for r in rows}):
        group = [r for r in rows if group_key(r) == (case, estimator, excitation, noise)]
        summary: dict[str, Any] = {
            "case": case,
            "estimator": estimator,
            "excitation": excitation,
            "noise_mm": noise,
            "seeds": len(group),
        }
        for key in (
            "param_error_online_m",
            "param_error_batch_m",
            "param_error_ratio",
            "heldout_rms_online_mm",
            "heldout_rms_batch_mm",
            "heldout_rms_ratio",
            "time_within_0.1mm_s",
            "batch_wall_s",
        ):
            values = np.array([r[key] for r in group], dtype=float)
            summary[key] = float(np.median(values))  # NaN (never within) sorts last
            if key == "time_within_0.1mm_s":
                summary["time_within_0.1mm_s_max"] = float(np.max(values))
                summary["seeds_within_0.1mm"] = int(np.isfinite(values).sum())
        out.append(summary)
    return out


def _within(row: dict[str, Any]) -> str:
    """Median time within 0.1 mm (and its maximum) when every seed gets there, else how many
    seeds do, or "never"."""
    within, seeds = row["seeds_within_0.1mm"], row["seeds"]
    if within == seeds:
        return f"{row['time_within_0.1mm_s']:.2f} (max {row['time_within_0.1mm_s_max']:.2f})"
    return f"{within} of {seeds} seeds" if within else "never"


def _ratio(row: dict[str, Any], which: str) -> str:
    """Online / batch ratio, or "-" without noise (both errors are round-off) or if not finite."""
    value = row["param_error_ratio" if which == "param" else "heldout_rms_ratio"]
    return f"{value:.2f}" if row["noise_mm"] > 0 and np.isfinite(value) else "-"


def accuracy_markdown(summary: list[dict[str, Any]]) -> str:
    """The :func:`summarise` rows as the markdown table of ``docs/performance.md``.

    Errors in [mm]; ratios online / batch (not shown without noise, where both are round-off);
    the last column is the median time within 0.1 mm held-out RMS (and its maximum) when every
    seed gets there, else how many seeds do.
    """
    lines = [
        "| case | estimator | excitation | noise [mm] | param error online [mm] | batch [mm] "
        "| ratio "
        "| held-out RMS online [mm] | batch [mm] | ratio | within 0.1 mm [s] |",
        "|---|---|---|---:|---:|---:|---:|---:|---:|---:|---|",
    ]
    for row in summary:
        when, param_ratio, rms_ratio = _within(row), _ratio(row, "param"), _ratio(row, "heldout")
        lines.append(
            f"| `{row['case']}` | {row['estimator']} | {row.get('excitation', 'default')} "
            f"| {row['noise_mm']:.2f} "
            f"| {row['param_error_online_m'] * 1e3:.4f} | {row['param_error_batch_m'] * 1e3:.4f} "
            f"| {param_ratio} "
            f"| {row['heldout_rms_online_mm']:.4f} | {row['heldout_rms_batch_mm']:.4f} "
            f"| {rms_ratio} | {when} |"
        )
    return "\n".join(lines) + "\n"


def accuracy_table(summary: list[dict[str, Any]]) -> Any:
    """A rich table of :func:`summarise` rows."""
    from rich.table import Table

    table = Table(title="online vs batch least squares (medians over seeds)")
    columns = [
        ("case", lambda r: r["case"]),
        ("estimator", lambda r: r["estimator"]),
        ("excitation", lambda r: r.get("excitation", "default")),
        ("noise [mm]", lambda r: f"{r['noise_mm']:.2f}"),
        ("param err online [m]", lambda r: f"{r['param_error_online_m']:.2e}"),
        ("param err batch [m]", lambda r: f"{r['param_error_batch_m']:.2e}"),
        ("ratio", lambda r: _ratio(r, "param")),
        ("held-out RMS online [mm]", lambda r: f"{r['heldout_rms_online_mm']:.4f}"),
        ("held-out RMS batch [mm]", lambda r: f"{r['heldout_rms_batch_mm']:.4f}"),
        ("ratio", lambda r: _ratio(r, "heldout")),
        ("within 0.1 mm [s]", _within),
    ]
    for title, _ in columns:
        table.add_column(title, justify="left" if title == "case" else "right", overflow="fold")
    for row in summary:
        table.add_row(*(cell(row) for _, cell in columns))
    return table
