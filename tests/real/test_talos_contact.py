"""examples/real/talos_contact.py on a synthetic TALOS contact session (tests/real/conftest.py).

The session has a known full-model error on TALOS' torso and left arm, an unknown board frame
and contact point, and 0.2 mm noise per axis: the full model, fitted on each fold's training
rows, must predict the held-out rows to the noise (the RMS of the error norm of three axes of
0.2 mm noise is 0.35 mm; the fit's own error adds a little), while the registration cannot (the
joint errors of 2 mm, 3 mrad and 10 mrad stay). The real file's checksum is not this one's.
"""

from __future__ import annotations

import numpy as np


def test_the_full_model_predicts_held_out_contacts_to_the_noise(
    load_example, talos_session, capsys, tmp_path
):
    urdf, path, _, _ = talos_session
    out = tmp_path / "talos.json"
    results = load_example("talos_contact").main([str(urdf), str(path), "--models",
                                          "registration,full", "--prior-scale", "none",
                                          "--json", str(out)])  # fmt: skip
    printed = capsys.readouterr().out
    assert "61 postures of 9 joints" in printed and "NOT the published file" in printed
    by = {r["model"]: r for r in results}
    assert by["full"]["position_rms_mm"] < 0.5
    assert by["registration"]["position_rms_mm"] > 1.0
    folds = by["full"]["folds"]
    assert [len(f["held_out_rows"]) for f in folds] == [13, 12, 12, 12, 12]
    assert sorted(np.concatenate([f["held_out_rows"] for f in folds]).tolist()) == list(range(61))
    assert out.is_file()
