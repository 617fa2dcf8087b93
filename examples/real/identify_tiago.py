"""adaptkin's full-model calibration of the TIAGo on real motion-capture postures (FIGAROH's
examples), calibrated on one session and judged on the others.

Usage: ``python examples/real/identify_tiago.py URDF TRAIN.log.csv TEST.log.csv ...`` with the
logs written by ``tiago_session_to_log.py`` (docs/real-data.md). For each preset (translations,
offsets, full; always with the base and the marker), :func:`adaptkin.calibration.
geometric_identification.identify_geometry` fits the training session with priors chosen by
5-fold cross-validation over its postures, and the held-out RMS of the marker position [mm] is
printed for every test session, with the cross-validated RMS the training data alone give.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

from adaptkin.calibration.geometric_fit import predict
from adaptkin.calibration.geometric_identification import identify_geometry, log_arrays
from adaptkin.io.logs import read_log
from adaptkin.model.robot import Robot

FRAME = "wrist_ft_tool_link"

urdf, train_path, *test_paths = (Path(a) for a in sys.argv[1:])
robot = Robot.from_urdf(urdf)
train = read_log(train_path, robot=robot)
tests = {p.name.split("_static")[0]: read_log(p, robot=robot) for p in test_paths}
print(f"train {train_path.name}: {len(train)} postures; URDF {urdf.name}")
for model in ("translations", "offsets", "full"):
    start = time.perf_counter()
    ident = identify_geometry(robot, FRAME, train, model, base=True, marker=True, compare=False)
    seconds = time.perf_counter() - start
    cells = []
    for name, log in tests.items():
        q, x, _ = log_arrays(robot, log)
        x_model, _, _ = predict(ident.geometry, ident.fit.theta, q)
        cells.append(f"{name} {np.sqrt(np.mean(np.sum((x_model - x) ** 2, axis=1))) * 1e3:.2f}")
    cv = ident.cv_by_scale[str(ident.prior_scale)] * 1e3
    print(
        f"{model:12s} {len(ident.fit.identified)}/{ident.geometry.size} identified, prior scale "
        f"{ident.prior_scale}, train {ident.fit.rms * 1e3:.2f}, CV {cv:.2f}, held-out [mm]: "
        + ", ".join(cells)
        + f" ({seconds:.1f} s)"
    )
