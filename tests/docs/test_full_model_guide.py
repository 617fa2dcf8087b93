"""docs/calibrating-with-the-full-model.md, run as written: its shell commands (``adaptkin`` as
``python -m adaptkin.apps.cli``) in a fresh folder, what they print checked against the truth
the session was made from, then the page's Python block on what they wrote."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin

from adaptkin.calibration.frames_file import read_frames

ROOT = Path(__file__).resolve().parents[2]
PAGE = ROOT / "docs" / "calibrating-with-the-full-model.md"


def commands(text: str) -> list[str]:
    """The lines of the page's ```bash blocks (continuations joined)."""
    found = []
    for block in re.findall(r"```bash\n(.*?)```", text, re.S):
        found += [line for line in block.replace("\\\n", " ").splitlines() if line.strip()]
    return found


def run(line: str, cwd: Path) -> str:
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src"), "OPENBLAS_NUM_THREADS": "1"}
    if line.startswith("adaptkin "):
        line = f"{sys.executable} -m adaptkin.apps.cli " + line[len("adaptkin ") :]
    elif line.startswith("python examples/"):
        line = f"{sys.executable} {ROOT}/" + line[len("python ") :]
    done = subprocess.run(line, shell=True, cwd=cwd, env=env, capture_output=True, text=True,
                          timeout=900)  # fmt: skip
    assert done.returncode == 0, f"{line}\n{done.stdout[-2000:]}\n{done.stderr[-3000:]}"
    return done.stdout


def test_the_full_model_guide_runs_and_reaches_the_noise_floor(tmp_path: Path) -> None:
    text = PAGE.read_text()
    lines = commands(text)
    assert [line.split()[:2] for line in lines] == [
        ["python", "examples/full_model_session.py"],
        ["adaptkin", "convert"],
        ["adaptkin", "convert"],
        ["adaptkin", "identify"],
        ["adaptkin", "convert"],
        ["adaptkin", "check"],
        ["adaptkin", "identify"],
        ["adaptkin", "check"],
    ]
    outputs = [run(line, tmp_path) for line in lines]
    truth = json.loads((tmp_path / "session" / "truth.json").read_text())
    for name in ("calibration", "validation"):
        alignment = json.loads((tmp_path / "session" / f"{name}.alignment.json").read_text())
        error = abs(alignment["latency_s"] - truth["latency_s"])
        assert error < 5e-5 and error < 4 * alignment["latency_std_s"] + 1e-6, alignment
    identify = outputs[3]
    held_out = float(re.search(r"held-out RMS on validation.csv: ([0-9.]+) mm", identify)[1])
    noise = 1e-4 * 3**0.5 * 1e3  # [mm]: 0.1 mm per axis
    assert held_out < 1.1 * noise, identify
    assert "(best: full)" in identify
    report = json.loads((tmp_path / "session" / "calibrated" / "report.json").read_text())
    assert len(report["identified"]) == 30 and report["hints"]
    # the page's Python block on what the commands wrote: the reloaded URDF and frames.json
    code = re.findall(r"```python\n(.*?)```", text, re.S)
    assert len(code) == 1
    done = subprocess.run([sys.executable, "-c", code[0]], cwd=tmp_path, capture_output=True,
                          text=True, env={**os.environ, "PYTHONPATH": str(ROOT / "src")},
                          timeout=600)  # fmt: skip
    assert done.returncode == 0, done.stderr[-3000:]
    reloaded = float(re.search(r"held-out RMS: ([0-9.]+) mm", done.stdout)[1])
    assert abs(reloaded - held_out) < 1e-3, (reloaded, held_out)
    # section 5, the moved tracker: the fit is at the noise, the marker kept, and the two bases
    # differ by the tracker's motion
    registered = outputs[6]
    before_check, after_check = (
        float(re.search(r"position error: RMS ([0-9.]+) mm", outputs[k])[1]) for k in (5, 7)
    )
    assert before_check > 100.0 and after_check < 1.05 * noise, (before_check, after_check)
    assert "WARNING: outside the calibration's joint range" in outputs[5]
    fit = float(re.search(r"fit RMS ([0-9.]+) mm", registered)[1])
    assert fit < 1.05 * noise and "6 of 6 parameters identified" in registered, registered
    before = read_frames(tmp_path / "session" / "calibrated" / "frames.json")
    after = read_frames(tmp_path / "session" / "registered" / "frames.json")
    np.testing.assert_array_equal(after.marker_xyz, before.marker_xyz)

    def pose(frames):
        return pin.SE3(pin.rpy.rpyToMatrix(np.array(frames.base_rpy)), frames.base_xyz)

    motion = pose(after) * pose(before).inverse()
    move = truth["moved"]["motion"]
    assert np.linalg.norm(motion.translation - move["xyz"]) < 1e-4
    assert np.linalg.norm(pin.log3(motion.rotation.T @ pin.rpy.rpyToMatrix(*move["rpy"]))) < 1e-4
