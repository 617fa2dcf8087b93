"""The paper's experiment (Sec. V) through the generic machinery, seeded and checked."""

from __future__ import annotations

import numpy as np
import pytest
from click.testing import CliRunner

from adaptkin.apps.cli import main
from adaptkin.sim.presets import paper_experiment, robot_path
from adaptkin.sim.run_result import REQUIRED_KEYS, RunResult


def check_paper_figures(result: RunResult) -> None:
    """The convergence figures the issue asks for."""
    phi_error = np.abs(result.phi_error).max(axis=1)
    assert phi_error[result.at(2.0) :].max() <= 1e-3
    assert phi_error[-1] <= 1e-5
    assert result.error_norm[result.at(6.0) :].max() <= 2e-3
    # exponential decay: the envelopes of both errors shrink by >= 2x every second up to 5 s
    envelope_phi = [phi_error[result.at(s) :].max() for s in range(6)]
    envelope_e = [result.error_norm[result.at(s) :].max() for s in range(6)]
    assert np.all(np.array(envelope_phi[1:]) <= 0.5 * np.array(envelope_phi[:-1]))
    assert np.all(np.array(envelope_e[1:]) <= 0.5 * np.array(envelope_e[:-1]))


@pytest.fixture(scope="module")
def paper_run() -> RunResult:
    return paper_experiment(duration=20.0, rate=1000.0).run()


def test_paper_case_converges_as_in_the_paper(paper_run):
    check_paper_figures(paper_run)
    np.testing.assert_array_equal(paper_run.phi_true, [0.6, 0.4])
    np.testing.assert_array_equal(paper_run.phi_initial, [0.2, 0.2])
    np.testing.assert_allclose(paper_run.x[0], [0.9265, -0.2877], atol=1e-4)  # paper: x(0)


def test_run_npz_round_trips_with_the_documented_schema(paper_run, tmp_path):
    path = paper_run.save(tmp_path / "run.npz")
    with np.load(path) as data:
        assert set(REQUIRED_KEYS) <= set(data.files)
        K = len(data["t"])
        assert data["x"].shape == data["e"].shape == (K, 2)
        assert data["tau"].shape == (K, 2) and data["q"].shape == (K, 2)
        assert data["phi_hat"].shape == (K, 2) and data["lambda_min"].shape == (K,)
        assert list(data["param_names"]) == ["joint2.x", "ee_joint.x"]
    loaded = RunResult.load(path)
    np.testing.assert_array_equal(loaded.phi_hat, paper_run.phi_hat)
    assert loaded.frame == "ee_link" and loaded.joints == ["joint1", "joint2"]


def test_paper_command_writes_figures_and_run(tmp_path):
    result = CliRunner().invoke(main, ["paper", "--duration", "1", "--out", str(tmp_path)])
    assert result.exit_code == 0, result.output
    for name in ("tracking_error", "control_input", "parameter_estimates", "parameter_errors"):
        assert (tmp_path / f"{name}.png").stat().st_size > 10_000
    assert "joint2.x" in result.output and "ee_joint.x" in result.output
    assert RunResult.load(tmp_path / "run.npz").t[-1] == pytest.approx(1.0)


def test_simulate_command_reproduces_the_paper_from_urdfs(tmp_path):
    args = [
        "simulate",
        "--urdf", str(robot_path("planar_2link_guess")),
        "--true-urdf", str(robot_path("planar_2link")),
        "--frame", "ee_link", "--axes", "x,y", "--joints", "joint1,joint2",
        "--params", "joint2.x,ee_joint.x", "--trajectory", "paper",
        "--q0=-0.5,0.5", "--bounds", "0.05:1.5", "--no-plots",
        "--out", str(tmp_path),
    ]  # fmt: skip
    result = CliRunner().invoke(main, args)
    assert result.exit_code == 0, result.output
    run = RunResult.load(tmp_path / "run.npz")
    np.testing.assert_array_equal(run.phi_initial, [0.2, 0.2])
    check_paper_figures(run)


def test_simulate_command_reports_bad_names_with_valid_ones(tmp_path):
    args = [
        "simulate",
        "--urdf", str(robot_path("planar_2link")),
        "--true-urdf", str(robot_path("planar_2link")),
        "--frame", "tip", "--axes", "x,y", "--joints", "joint1,joint2",
        "--params", "joint2.x", "--out", str(tmp_path),
    ]  # fmt: skip
    result = CliRunner().invoke(main, args)
    assert result.exit_code == 2
    assert "FrameNotFound" in result.output and "ee_link" in result.output
