"""adaptkin's full-model calibration of the TIAGo on real motion-capture postures (FIGAROH's
examples), calibrated on one session and judged on the others.

Usage: ``python examples/real/identify_tiago.py URDF TRAIN.log.csv TEST.log.csv ...
[--every-scale]`` with the logs written by ``tiago_session_to_log.py`` (docs/real-data.md). For
each preset (translations, offsets, full; always with the base and the marker),
:func:`adaptkin.calibration.geometric_identification.identify_geometry` fits the training
session with priors chosen by 5-fold cross-validation over its postures, and the held-out RMS
of the marker position [mm] is printed for every test session, with the cross-validated RMS the
training data alone give, and the parameters held at the prior mean by the informative-column
rule. ``--every-scale`` also prints, for the full model, the fit at every prior scale the
cross-validation tried (its CV RMS and held-out RMS): what the choice was between.
``--prior-log LOG`` chooses the prior scale on that session instead
(``identify_geometry(prior_log=...)``), which is then no longer a held-out session: with the
protocol's roles, the validation session chooses and the two confirmation sessions judge.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

from adaptkin.calibration.geometric_fit import predict
from adaptkin.calibration.geometric_identification import (
    PRIOR_SCALES,
    GeometricIdentification,
    identify_geometry,
    log_arrays,
)
from adaptkin.io.logs import MeasurementLog, read_log
from adaptkin.model.robot import Robot

FRAME = "wrist_ft_tool_link"


def held_out(ident: GeometricIdentification, tests: dict[str, MeasurementLog]) -> str:
    """``name rms, ...`` [mm] of the fitted model on every test log."""
    cells = []
    for name, log in tests.items():
        q, x, _ = log_arrays(ident.geometry.robot, log)
        x_model, _, _ = predict(ident.geometry, ident.fit.theta, q)
        cells.append(f"{name} {np.sqrt(np.mean(np.sum((x_model - x) ** 2, axis=1))) * 1e3:.2f}")
    return ", ".join(cells)


def weak(ident: GeometricIdentification) -> str:
    names = ident.geometry.names
    return ", ".join(names[k] for k in ident.fit.weak) or "none"


def main(argv: list[str]) -> None:
    every = "--every-scale" in argv
    argv = [a for a in argv if a != "--every-scale"]
    prior_path = None
    if "--prior-log" in argv:
        at = argv.index("--prior-log")
        prior_path = Path(argv[at + 1])
        argv = argv[:at] + argv[at + 2 :]
    urdf, train_path, *test_paths = (Path(a) for a in argv)
    robot = Robot.from_urdf(urdf)
    train = read_log(train_path, robot=robot)
    prior_log = None if prior_path is None else read_log(prior_path, robot=robot)
    tests = {
        p.name.split("_static")[0]: read_log(p, robot=robot) for p in test_paths if p != prior_path
    }
    print(f"train {train_path.name}: {len(train)} postures; URDF {urdf.name}")
    for model in ("translations", "offsets", "full"):
        start = time.perf_counter()
        ident = identify_geometry(robot, FRAME, train, model, base=True, marker=True,
                                  compare=False, prior_log=prior_log)  # fmt: skip
        seconds = time.perf_counter() - start
        scores = ident.prior_log_rms_by_scale or ident.cv_by_scale
        label = "on the prior log" if ident.prior_log_rms_by_scale else "CV"
        print(
            f"{model:12s} {len(ident.fit.identified)}/{ident.geometry.size} identified, "
            f"{len(ident.fit.fitted)} fitted, prior scale {ident.prior_scale}, train "
            f"{ident.fit.rms * 1e3:.2f}, {label} {scores[str(ident.prior_scale)] * 1e3:.2f}, "
            f"held-out [mm]: {held_out(ident, tests)} ({seconds:.1f} s); held at the prior: "
            f"{weak(ident)}"
        )
        if every and model == "full" and prior_log is None:
            for scale in PRIOR_SCALES:
                one = identify_geometry(robot, FRAME, train, model, True, True,
                                        prior_scales=(scale,), compare=False)  # fmt: skip
                print(
                    f"  scale {scale}: CV {ident.cv_by_scale[str(scale)] * 1e3:.2f}, "
                    f"{len(one.fit.fitted)} fitted, train {one.fit.rms * 1e3:.2f}, held-out "
                    f"[mm]: {held_out(one, tests)}; held at the prior: {weak(one)}"
                )


if __name__ == "__main__":
    main(sys.argv[1:])
