"""``report.html``: self-contained, with residuals, combinations, identifiability, held-out error,
joint ranges, and a warning when the held-out data leave the learned joint ranges."""

from __future__ import annotations

import numpy as np
import pytest
from click.testing import CliRunner
from report_shots import orange_fraction, rendered_report

from adaptkin.calibration.joint_ranges import joint_ranges, range_warnings


def test_range_warnings_name_joints_used_beyond_the_learned_range() -> None:
    learned = joint_ranges(["a", "b", "c"], np.array([[0.0, -1.0, 0.3], [1.0, 1.0, 0.3]]))
    assert learned == {"a": (0.0, 1.0), "b": (-1.0, 1.0), "c": (0.3, 0.3)}
    used = {"a": (-0.05, 1.05), "b": (-1.5, 0.0), "c": (-1.0, 1.0)}
    lines = range_warnings(learned, used)
    assert [line.split(":")[0] for line in lines] == ["b", "c"]  # a: within 10 % of its span
    assert "did not move" in lines[1] and "did not move" not in lines[0]
    assert range_warnings(learned, learned) == []


@pytest.fixture(scope="module")
def logs(tmp_path_factory):  # type: ignore[no-untyped-def]
    """A UR5 log where only the first three joints move, and a held-out log where all six do."""
    from adaptkin import ParameterSet, Robot, Task
    from adaptkin.calibration.identifiability import chain_parameter_names
    from adaptkin.calibration.urdf_export import write_calibrated_urdf
    from adaptkin.sim.simulated_log import SensorModel, excitation, jittered_times, simulate_log

    folder = tmp_path_factory.mktemp("logs")
    nominal = Robot.from_catalogue("ur5")
    parameters = ParameterSet(nominal, chain_parameter_names(nominal, "tool0"))
    phi = parameters.nominal + np.random.default_rng(3).normal(0.0, 2e-3, len(parameters))
    truth = parameters.apply(nominal, phi)
    joints = [nominal.model.names[j] for j in range(1, 7)]
    task = Task.create(nominal, "tool0", "x,y,z", joints, square=False)
    q0 = np.array([0.0, -1.2, 1.2, -1.5, -1.5, 0.0])
    sensor = SensorModel(noise_std=1e-4, dropout=0.0, outliers=0)
    times = jittered_times(20.0, 50.0, seed=1)
    q = excitation(times, q0, 0.8, seed=2)
    q[:, 3:] = q0[3:]  # the wrist stays still while calibrating
    simulate_log(truth, task, times, q, sensor, seed=3).write(folder / "train.csv")
    q_v = excitation(jittered_times(10.0, 50.0, seed=4), q0, 0.8, seed=5)
    simulate_log(truth, task, jittered_times(10.0, 50.0, seed=4), q_v, sensor, seed=6).write(
        folder / "validate.csv"
    )
    write_calibrated_urdf(nominal.urdf_path, folder / "nominal.urdf", {})
    return folder, joints


def test_identify_warns_and_reports_when_validated_beyond_the_learned_ranges(logs, tmp_path):
    from adaptkin.apps.cli import main

    folder, joints = logs
    out = tmp_path / "id"
    done = CliRunner().invoke(main, [
        "identify", "--urdf", str(folder / "nominal.urdf"), "--log", str(folder / "train.csv"),
        "--frame", "tool0", "--joints", ",".join(joints), "--validate",
        str(folder / "validate.csv"), "--out", str(out),
    ])  # fmt: skip
    assert done.exit_code == 0, done.output
    warned = [line for line in done.output.splitlines() if line.startswith("WARNING")]
    still = {line.split(": ")[2] for line in warned if "did not move during calibration" in line}
    assert still == set(joints[3:])  # the wrist joints, which the training log never moved
    page = (out / "report.html").read_text()
    assert 'id="range-warning"' in page and "data:image/png;base64," in page
    for name in joints[3:]:
        assert f"{name}: used over" in page
    for heading in ("Residuals per sample", "Identified parameters", "std [mm]", "Identifiability",
                    "Held-out error", "Joint ranges"):  # fmt: skip
        assert heading in page
    assert "http://" not in page and "https://" not in page and "<script" not in page

    # the warning box (light yellow) at the top, the calibrated residuals in orange below
    image = rendered_report(out / "report.html", tmp_path / "report.png")
    assert orange_fraction(image) > 0.005, "no residual plot"


def test_simulate_writes_its_report(tmp_path):
    from adaptkin.apps.cli import main

    out = tmp_path / "sim"
    done = CliRunner().invoke(main, ["simulate", "--robot", "ur10", "--axes", "x,y,z",
                                     "--duration", "1", "--rate", "250", "--no-plots",
                                     "--out", str(out)])  # fmt: skip
    assert done.exit_code == 0, done.output
    page = (out / "report.html").read_text()
    assert "error vs truth [mm]" in page and "Held-out error" in page
    assert "data:image/png;base64," in page and "<script" not in page
