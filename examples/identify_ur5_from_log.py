"""Identify a UR5 from a simulated tracker log, and check it against the noise-free solution.

Build the logs (``make_ur5_log.py``), run the identification on the noisy log and on the
noise-free one, validate both on the held-out log, and print the figures of the docs page
"Calibrating a physical arm". Run: ``python examples/identify_ur5_from_log.py``.
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import numpy as np

from adaptkin.arms.catalogue import get_robot
from adaptkin.calibration.identifiability import chain_parameter_names
from adaptkin.calibration.log_identification import identify_from_log, validate_on_log
from adaptkin.calibration.report import write_identification
from adaptkin.io.logs import read_log
from adaptkin.model.parameters import ParameterSet
from adaptkin.model.robot import Robot
from adaptkin.model.task import Task

sys.path.insert(0, str(Path(__file__).resolve().parent))
from make_ur5_log import make_logs  # noqa: E402

out = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(tempfile.mkdtemp(prefix="ur5_"))
make_logs(out / "logs")
entry = get_robot("ur5")
nominal = Robot.from_urdf(entry.urdf_path)
task = Task.create(nominal, "tool0", "x,y,z", entry.joints, square=False)
parameters = ParameterSet(nominal, chain_parameter_names(nominal, "tool0"))
held_out = read_log(out / "logs" / "validate.csv", robot=nominal)
held_out_clean = read_log(out / "logs" / "validate_clean.csv", robot=nominal)
rms = {}
for name in ("train", "train_clean"):
    log = read_log(out / "logs" / f"{name}.csv", robot=nominal)
    ident = identify_from_log(nominal, parameters, task, log)
    models = {"nominal": parameters.nominal, "calibrated": ident.calibrated}
    models["streaming"] = ident.streaming_completed
    validation = validate_on_log(nominal, parameters, task, models, held_out)
    write_identification(ident, nominal, task, out / name, entry.urdf_path, validation)
    rms[name] = validation["calibrated"]["rms"]
    print(
        f"{name:12s} held-out RMS [mm]: nominal {validation['nominal']['rms'] * 1e3:.4f}, "
        f"calibrated {validation['calibrated']['rms'] * 1e3:.4f}, "
        f"streaming {validation['streaming']['rms'] * 1e3:.4f}"
    )
    exact = validate_on_log(nominal, parameters, task, models, held_out_clean)
    print(
        f"{'':12s} on the noise-free held-out log [um]: nominal "
        f"{exact['nominal']['rms'] * 1e6:.4g}, calibrated {exact['calibrated']['rms'] * 1e6:.4g}, "
        f"streaming {exact['streaming']['rms'] * 1e6:.4g} (streaming / calibrated "
        f"{exact['streaming']['rms'] / exact['calibrated']['rms']:.2f})"
    )
    if name == "train":  # (noise-free data have no uncertainty to compare with)
        print(
            f"streaming vs batch: max |difference| / combined std = {np.max(ident.agreement):.2f}"
        )
ratio = rms["train"] / rms["train_clean"]
print(f"noisy / noise-free held-out RMS = {ratio:.4f} (done when <= 1.5, and noisy < 0.2 mm)")
print(f"results in {out}")
