"""``examples/rebuild_timeline.py``, which docs/full-geometry.md's rebuild figures come from, on a
short run: it prints the scores, the rebuilds and an end ratio that is its two figures'."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def test_it_prints_scores_rebuilds_and_the_end_ratio():
    out = subprocess.run(
        [sys.executable, str(ROOT / "examples/rebuild_timeline.py"), "--excitation", "default",
         "--duration", "1.5", "--rate", "250", "--prefixes", "--rebuild-steps", "20"],
        capture_output=True, text=True, check=True,
    ).stdout  # fmt: skip
    assert "rebuild_steps 20" in out
    assert re.search(r"t  0\.50 s: online [\d.]+ mm, batch of the samples so far [\d.]+ mm", out)
    spans = re.findall(r"rebuild from (\d+) points: ([\d.]+) s -> ([\d.]+) s", out)
    assert spans  # each ended within 20 steps of 4 ms
    assert all(float(end) - float(start) <= 20 * 0.004 + 1e-9 for _, start, end in spans)
    end = re.search(r"end: online ([\d.]+) mm, batch ([\d.]+) mm, online / batch ([\d.]+)", out)
    online, batch, ratio = map(float, end.groups())
    assert abs(online / batch - ratio) < 0.01 * ratio + 0.005
