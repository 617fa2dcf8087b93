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
With ``--every-scale``: ``--scales S,...`` (``none`` for no prior) tries those scales instead of
the library's, each with its own 5-fold CV; ``--compliance`` fits the full model with gravity
compliances there; ``--relaxed`` adds, per scale, the *relaxed* fit (the directions the
informative-column rule holds at that scale left out, the rest refitted without priors), with
its own CV (the same two steps inside every fold): a selection rule the library does not use,
printed to show what the CV would choose of it.
"""

from __future__ import annotations

import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from adaptkin.calibration.geometric_cross_validation import (
    cross_validation,
    folds_of,
    prior_sigmas,
)
from adaptkin.calibration.geometric_fit import FitSettings, fit_geometry, predict
from adaptkin.calibration.geometric_identification import (
    PRIOR_SCALES,
    GeometricIdentification,
    identify_geometry,
    log_arrays,
)
from adaptkin.io.logs import MeasurementLog, read_log
from adaptkin.model.geometric_model import GeometricModel
from adaptkin.model.geometry_parameters import preset_names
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


def rms_on(geometry: GeometricModel, theta: np.ndarray, q: np.ndarray, x: np.ndarray) -> float:
    """Position RMS [mm] of the model at ``theta`` on the observations ``(q, x)``."""
    x_model, _, _ = predict(geometry, theta, q)
    return float(np.sqrt(np.mean(np.sum((x_model - x) ** 2, axis=1)))) * 1e3


def relaxed_fit(
    geometry: GeometricModel, q: np.ndarray, x: np.ndarray, scale: float | None
) -> tuple[GeometricModel, np.ndarray, int]:
    """The relaxed fit at ``scale`` (module docstring): ``(model, theta, directions held)``."""
    settings = FitSettings()
    fit = fit_geometry(geometry, q, x, None, replace(settings, priors=prior_sigmas(scale)),
                       statistics=False)  # fmt: skip
    kept = [n for k, n in enumerate(geometry.names) if k not in fit.weak]
    model = GeometricModel(geometry.robot, geometry.frame, kept)
    return model, fit_geometry(model, q, x, None, settings, statistics=False).theta, len(fit.weak)


def every_scale(
    robot: Robot, train: MeasurementLog, tests: dict[str, MeasurementLog],
    scales: list[float | None], compliance: bool, relaxed: bool,
) -> None:  # fmt: skip
    """The full model at each prior scale: CV, fitted, train and held-out RMS [mm]."""
    geometry = GeometricModel(robot, FRAME, preset_names(robot, FRAME, "full", True, True,
                                                         compliance))  # fmt: skip
    q, x, _ = log_arrays(robot, train)
    held = {name: log_arrays(robot, log)[:2] for name, log in tests.items()}
    for scale in scales:
        settings = replace(FitSettings(), priors=prior_sigmas(scale))
        cv = cross_validation(geometry, q, x, None, settings)
        fit = fit_geometry(geometry, q, x, None, settings)
        scores = ", ".join(f"{n} {rms_on(geometry, fit.theta, *d):.2f}" for n, d in held.items())
        print(f"  scale {scale}: CV {cv.rms * 1e3:.2f}, {len(fit.fitted)} fitted, train "
              f"{fit.rms * 1e3:.2f}, held-out [mm]: {scores}")  # fmt: skip
        if not relaxed:
            continue
        squares = []
        for fold in folds_of(len(q), 5):
            rest = np.setdiff1d(np.arange(len(q)), fold)
            model, theta, _ = relaxed_fit(geometry, q[rest], x[rest], scale)
            squares.append(np.sum((predict(model, theta, q[fold])[0] - x[fold]) ** 2, axis=1))
        model, theta, weak_count = relaxed_fit(geometry, q, x, scale)
        scores = ", ".join(f"{n} {rms_on(model, theta, *d):.2f}" for n, d in held.items())
        print(f"    relaxed: CV {np.sqrt(np.mean(np.concatenate(squares))) * 1e3:.2f}, "
              f"{weak_count} held, train {rms_on(model, theta, q, x):.2f}, held-out [mm]: "
              f"{scores}")  # fmt: skip


def main(argv: list[str]) -> None:
    flags = ("--every-scale", "--compliance", "--relaxed")
    every, compliance, relaxed = (flag in argv for flag in flags)
    argv = [a for a in argv if a not in flags]
    scales: list[float | None] = list(PRIOR_SCALES)
    if "--scales" in argv:
        at = argv.index("--scales")
        scales = [None if s == "none" else float(s) for s in argv[at + 1].split(",")]
        argv = argv[:at] + argv[at + 2 :]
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
            every_scale(robot, train, tests, scales, compliance, relaxed)


if __name__ == "__main__":
    main(sys.argv[1:])
