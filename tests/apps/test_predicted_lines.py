"""Predicted beside measured accuracy in ``adaptkin simulate --model`` (apps/predicted_lines.py)."""

from __future__ import annotations

import json
from pathlib import Path

from click.testing import CliRunner

from adaptkin.apps.cli import main


def test_full_model_simulate_prints_and_writes_the_prediction(tmp_path: Path) -> None:
    args = ["simulate", "--robot", "ur5", "--model", "offsets", "--axes", "x,y,z", "--joints",
            "shoulder_pan_joint,shoulder_lift_joint,elbow_joint", "--duration", "1", "--rate",
            "250", "--noise", "1e-4", "--out", str(tmp_path)]  # fmt: skip
    result = CliRunner().invoke(main, args)
    assert result.exit_code == 0, result.output
    summary = json.loads((tmp_path / "summary.json").read_text())
    prediction = json.loads((tmp_path / "prediction.json").read_text())
    predicted = prediction["predicted_held_out_rms_m"]
    measured = summary["held_out_rms_m"]["batch"]
    assert prediction["measured_held_out_rms_m"] == measured
    assert 0 < predicted < 1e-3
    assert 0.5 < predicted / measured < 2  # one seed: the same order
    assert "held-out error of the batch fit on the run: measured" in result.output
