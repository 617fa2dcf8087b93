"""Study runs of the full geometric model (``model = "full"`` in a spec's grid): scored as the
translation runs, seeded, refused where the model has no such factor; translation run ids kept."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from adaptkin.exceptions import InvalidArgument
from adaptkin.studies.run_one import RESULT_COLUMNS, run_one
from adaptkin.studies.run_spec import RunSpec
from adaptkin.studies.runner import run_study
from adaptkin.studies.spec import StudySpec
from adaptkin.studies.table import read_rows

UR5 = {"robot": "ur5", "axes": "x,y,z,rx,ry,rz", "duration": 3.0, "rate": 500.0}


def test_a_full_model_run_converges_and_repeats():
    run = RunSpec(**UR5, model="full", seed=1)
    row = run_one(run)
    assert row["error"] == "", row["error"]
    assert set(RESULT_COLUMNS) <= set(row)
    # noise-free: the held-out error of the online estimate far below the nominal model's
    assert row["heldout_nominal_mm"] > 5.0 and row["heldout_rms_mm"] < 1e-3
    assert math.isfinite(row["time_to_100um_s"]) and row["time_to_100um_s"] < 3.0
    # a 6R arm measured in 6-D pose, no base: 4 per revolute joint + 6 identified, estimated
    assert row["n_params"] == 30 and math.isnan(row["lambda_min_final"])
    again = run_one(run)
    assert again["heldout_rms_mm"] == row["heldout_rms_mm"]  # a pure function of the spec


def test_factors_the_full_model_does_not_have_are_refused():
    for name, value in (("estimator", "stack"), ("glitch_rate", 0.01), ("initial_error", 1e-3),
                        ("amplitude", 0.4), ("frequency_scale", 2.0)):  # fmt: skip
        with pytest.raises(InvalidArgument, match=name):
            RunSpec(robot="ur5", model="full", **{name: value})
    with pytest.raises(InvalidArgument, match="model"):
        RunSpec(robot="ur5", model="rotations")


def test_a_translation_runs_id_does_not_depend_on_the_new_fields():
    plain = RunSpec(robot="ur5", axes="x,y,z")
    assert plain.run_id == RunSpec(robot="ur5", axes="x,y,z", perturb_angle=0.1).run_id
    assert plain.run_id != RunSpec(robot="ur5", axes="x,y,z", model="full").run_id


def test_a_study_grid_over_the_model(tmp_path: Path):
    spec = StudySpec.from_dict({
        "study": {"name": "models", "timeout": 120.0},
        "defaults": {"duration": 2.0, "rate": 250.0, "noise_std": 1e-4},
        "arms": [{"name": "ur5", "robot": "ur5", "axes": "x,y,z,rx,ry,rz"}],
        "grid": {"model": ["translations", "full"]},
    })  # fmt: skip
    run_study(spec, tmp_path, serial=True)
    rows = {r["model"]: r for r in read_rows(tmp_path)}
    assert set(rows) == {"translations", "full"}
    assert all(r["error"] == "" for r in rows.values()), [r["error"] for r in rows.values()]
    assert rows["full"]["n_params"] > rows["translations"]["n_params"]
