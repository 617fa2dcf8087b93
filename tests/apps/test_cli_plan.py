"""``adaptkin plan``: the posture CSV, the evaluation of given postures, the FIGAROH comparison."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from adaptkin.apps.cli import main
from adaptkin.arms.setup import chain_joints, load_robot
from adaptkin.model.task import Task

JOINTS = [
    "shoulder_pan_joint",
    "shoulder_lift_joint",
    "elbow_joint",
    "wrist_1_joint",
    "wrist_2_joint",
    "wrist_3_joint",
]


def test_plan_writes_postures_within_limits_and_evaluate_reproduces_the_prediction(
    tmp_path: Path,
) -> None:
    plan_csv, plan_json = tmp_path / "postures.csv", tmp_path / "plan.json"
    args = ["plan", "--robot", "ur5", "--postures", "10", "--candidates", "300",
            "--csv", str(plan_csv), "--json", str(plan_json)]  # fmt: skip
    result = CliRunner().invoke(main, args)
    assert result.exit_code == 0, result.output
    with plan_csv.open() as handle:
        rows = list(csv.reader(handle))
    assert rows[0] == JOINTS
    postures = np.array(rows[1:], dtype=float)
    assert postures.shape == (10, 6)
    model = load_robot("ur5").model
    assert np.all(postures >= model.lowerPositionLimit) and np.all(
        postures <= model.upperPositionLimit
    )
    plan = json.loads(plan_json.read_text())
    predicted = plan["predicted"]["held_out_rms_m"]
    assert 0 < predicted < plan["predicted_random_plan"]["held_out_rms_m"]
    assert "predicted held-out position error" in result.output

    evaluated = tmp_path / "evaluated.json"
    args = ["plan", "--robot", "ur5", "--evaluate", str(plan_csv), "--json", str(evaluated)]
    result = CliRunner().invoke(main, args)
    assert result.exit_code == 0, result.output
    again = json.loads(evaluated.read_text())
    assert again["held_out_rms_m"] == pytest.approx(predicted, rel=1e-9)
    assert again["postures"] == 10


def test_plan_needs_exactly_one_of_postures_and_evaluate(tmp_path: Path) -> None:
    for extra in ([], ["--postures", "5", "--evaluate", __file__]):
        result = CliRunner().invoke(main, ["plan", "--robot", "ur5", *extra])
        assert result.exit_code == 2
        assert "give either --postures N or --evaluate FILE" in result.output
    bad = tmp_path / "bad.csv"
    bad.write_text("shoulder_pan_joint\n0.1\n")
    result = CliRunner().invoke(main, ["plan", "--robot", "ur5", "--evaluate", str(bad)])
    assert result.exit_code == 2
    assert "no column for shoulder_lift_joint" in result.output


def test_figaroh_selections_are_scored_beside_adaptkin() -> None:
    pytest.importorskip("figaroh")
    from adaptkin.apps.plan_peer import compare_with_figaroh

    robot = load_robot("ur5")
    task = Task.create(robot, "tool0", "x,y,z", chain_joints(robot, "tool0"), square=False)
    rows = compare_with_figaroh(robot, task, "translations", False, False, 8, 1e-4, 40, 50, 0, 2)
    assert not [r for r in rows if "failed" in r]
    by_method = {r["method"]: r for r in rows}
    assert set(by_method) == {
        "adaptkin", "adaptkin-heldout", "figaroh-socp", "figaroh-socp-same", "figaroh-detmax",
        "random",
    }  # fmt: skip
    ours = by_method["adaptkin"]
    for row in rows:
        assert row["postures"] == 8
        if row["method"] != "adaptkin-heldout":  # its own criterion is the held-out error
            assert ours["log_det"] >= row["log_det"] - 1e-9
        assert np.isfinite(row["measured_mm"]) and row["measured_mm"] > 0
        assert np.isfinite(row["paired_se_mm"])
    assert by_method["figaroh-detmax"]["paired_mm"] == 0.0


def test_paired_difference_is_the_mean_and_standard_error_of_the_per_seed_gap() -> None:
    from adaptkin.apps.plan_measured import paired_difference

    e, reference = np.array([1.0, 2.0, 6.0]) * 1e-3, np.array([0.5, 1.0, 2.5]) * 1e-3
    gaps = np.array([0.5, 1.0, 3.5])
    result = paired_difference(e, reference)
    assert result["paired_mm"] == pytest.approx(gaps.mean())
    assert result["paired_se_mm"] == pytest.approx(gaps.std(ddof=1) / np.sqrt(3))


def test_plan_with_a_prior_designs_over_its_draws_and_predicts_under_it(tmp_path: Path) -> None:
    out = tmp_path / "plan.json"
    base = ["plan", "--robot", "ur5", "--model", "full", "--marker", "--postures", "10",
            "--candidates", "60", "--json", str(out)]  # fmt: skip
    result = CliRunner().invoke(main, [*base, "--prior", "2"])
    assert result.exit_code == 0, result.output
    plan = json.loads(out.read_text())
    assert plan["prior_draws"] == 2
    assert "pseudo-Bayesian D-optimal (2 draws" in result.output
    # the nominal marker hides combinations any true arm has: the prior predicts more error
    assert plan["predicted_held_out_rms_under_prior_m"] > plan["predicted"]["held_out_rms_m"]
    result = CliRunner().invoke(main, [*base, "--prior", "2", "--criterion", "heldout"])
    assert result.exit_code == 2
    assert "average the log det criterion" in result.output
