"""examples/real/figaroh_talos.py on the synthetic TALOS contact session (``conftest.py``).

The session's truth is a full-model error on the nine logged joints, measured with 0.2 mm noise
per axis: a model that can represent it predicts a held-out posture to the noise, whose error
norm has an RMS of ``sqrt(3) * 0.2 = 0.35`` mm, times ``sqrt(1 + p / (3 n))`` for the estimate's
own error (about 1.1 with p = 38 parameters fitted on n = 48 or 49 postures): about 0.39 mm, so
FIGAROH's ``full_params`` must be below 0.5 mm (and cannot be below the noise's 0.35 mm by much:
above 0.3 mm); the registration, which leaves the joint errors (2 mm, 3 mrad, 10 mrad) in place,
must be off by more than 1 mm. Without the ridge, adaptkin's solver on FIGAROH's parameter sets
must give FIGAROH's pooled figure; with the shipped ridge (1e-3), which adaptkin's refit lacks, the
output must not claim agreement.
"""

from __future__ import annotations

import pytest


def test_figaroh_full_params_predicts_held_out_rows_to_the_noise(
    load_example, talos_session, capsys
):
    pytest.importorskip("figaroh")
    urdf, path, _, _ = talos_session
    results = load_example("figaroh_talos").main([str(urdf), str(path), "--models",
                                          "registration,full_params", "--regularization", "0",
                                          "--adaptkin-refit"])  # fmt: skip
    printed = capsys.readouterr().out
    assert "NOT the published file" in printed  # a synthetic file
    assert "(the same cost)" in printed
    by = {r["model"]: r for r in results}
    full = by["full_params"]
    assert 0.3 < full["position_rms_mm"] < 0.5
    assert by["registration"]["position_rms_mm"] > 1.0  # the joint errors stay
    assert [f["parameters"] for f in by["registration"]["folds"]] == [9] * 5
    assert sorted(len(f["held_out_rows"]) for f in full["folds"]) == [12] * 4 + [13]
    refit = full["adaptkin_refit"]  # FIGAROH's sets, adaptkin's solver, the same cost
    assert refit["position_rms_mm"] == pytest.approx(full["position_rms_mm"], rel=1e-3)


def test_the_shipped_ridge_is_no_claim_of_agreement(load_example, talos_session, capsys):
    pytest.importorskip("figaroh")
    urdf, path, _, _ = talos_session
    results = load_example("figaroh_talos").main([str(urdf), str(path), "--models", "full_params",
                                          "--adaptkin-refit"])  # fmt: skip
    printed = capsys.readouterr().out
    assert "ridge sqrt(0.001)" in printed and "not a check of agreement" in printed
    assert results[0]["regularization"] == 1e-3
    assert results[0]["position_rms_mm"] < 0.5  # the ridge costs little on this session
