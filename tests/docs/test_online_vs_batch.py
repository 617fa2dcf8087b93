"""examples/online_vs_batch.py scores the same run as simulate --model full does."""

from __future__ import annotations

import importlib.util
from pathlib import Path

from adaptkin.arms.geometric_pipeline import simulate_geometry
from adaptkin.model.robot import Robot

ROOT = Path(__file__).resolve().parents[2]
ARM = ROOT / "tests" / "data" / "test_odd_gantry.urdf"


def test_the_example_scores_the_run_simulate_scores(capsys):
    path = ROOT / "examples" / "online_vs_batch.py"
    spec = importlib.util.spec_from_file_location("online_vs_batch", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    args = ["--axes", "x,y,z", "--seed", "1", "--duration", "2", "--rate", "250"]
    out = module.main([str(ARM), "tool", *args, "--every", "1"])
    printed = capsys.readouterr().out
    simulation = simulate_geometry(Robot.from_urdf(ARM), "tool", "x,y,z", None, "full", True,
                                   True, None, 0.002, 0.005, 2.0, 250.0, 1e-4, 1,
                                   batch=False)  # fmt: skip
    assert abs(out["held out online"] - simulation.held_out["online"]) < 1e-12
    assert sum(line.startswith("t ") for line in printed.splitlines()) == 2  # 1 s and 2 s
    assert "re-linearisations" in printed
    assert out["within the range"] > 0 and out["held out"] > 0
