"""``examples/excitation_ratios.py``, which docs/performance.md's ten-seed figures come from,
on an accuracy JSON made here: its ratios are those of the numbers given."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def test_it_prints_the_per_seed_and_rms_ratios(tmp_path):
    held = {"default": [0.02, 0.01, 0.03], "designed": [0.01, 0.01, 0.01]}
    runs = [
        {"case": "arm", "seed": s, "excitation": kind, "heldout_rms_online_mm": held[kind][s],
         "time_within_0.1mm_s": 1.0 + s}
        for kind in held for s in range(3)
    ]  # fmt: skip
    path = tmp_path / "runs.json"
    path.write_text(json.dumps({"runs": runs, "summary": []}))
    out = subprocess.run(
        [sys.executable, str(ROOT / "examples/excitation_ratios.py"), str(path)],
        capture_output=True, text=True, check=True,
    ).stdout  # fmt: skip
    assert "arm seed 0: default 0.02 mm / 1.00 s, designed 0.01 mm / 1.00 s, ratio 2.00" in out
    assert "arm seed 1:" in out and "ratio 1.00" in out
    expected = (sum(v**2 for v in held["default"]) / 3) ** 0.5 / 0.01
    assert f"ratio {expected:.2f} (bootstrap 95 %" in out
    assert "per seed >= 1.5 on 2 of 3" in out
