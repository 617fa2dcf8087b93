"""The full model's accuracy rows (``adaptkin accuracy --cases ur5_full``) carry the batch fit on
the run's own samples beside the online estimate, as the translation rows do."""

from __future__ import annotations

import numpy as np

from adaptkin.apps.accuracy_geometric import geometric_accuracy_run


def test_the_full_model_row_scores_the_batch_fit_on_the_same_run():
    row = geometric_accuracy_run("ur5_full", 0.0, 0, 5.0, rate=500.0)  # noise-free, short
    assert row["heldout_rms_nominal_mm"] > 1.0
    assert row["heldout_rms_batch_mm"] < 1e-9  # [mm]: the fit is exact on noise-free samples
    assert row["heldout_rms_online_mm"] < 1e-3
    assert np.isclose(
        row["heldout_rms_ratio"], row["heldout_rms_online_mm"] / row["heldout_rms_batch_mm"]
    )
    assert row["batch_wall_s"] > 0 and np.isfinite(row["param_error_batch_m"])


def test_the_rows_say_what_the_controller_estimated():
    # the 6-D pose task identifies 30 of the UR5's 54; "all" holds only world_joint.* (6)
    short = {"duration": 0.2, "rate": 250.0}
    identifiable = geometric_accuracy_run("ur5_full", 0.0, 0, **short)
    every = geometric_accuracy_run("ur5_full", 0.0, 0, online_parameters="all", **short)
    assert (identifiable["online_parameters"], identifiable["n_estimated"]) == ("identifiable", 30)
    assert (every["online_parameters"], every["n_estimated"]) == ("all", 48)
    assert identifiable["n_params"] == every["n_params"] == 54
