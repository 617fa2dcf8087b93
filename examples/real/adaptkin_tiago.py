"""adaptkin's full geometric calibration of the TIAGo on real motion-capture postures, held out.

The adaptkin side of ``figaroh_tiago.py``: fits :func:`adaptkin.calibration.geometric_fit.
fit_geometry` on one static-posture session (``TRAIN``) and prints the position error of marker
point 1 on other sessions (``TEST``...), for four model classes, each with the tracker frame
(``base.*``, 6) and the marker offset (``marker.*``, 3) estimated:

================  ==================================================================================
model             parameters (:mod:`adaptkin.model.geometry_parameters`)
================  ==================================================================================
``registration``  nominal joints; ``base.*`` + ``marker.*`` only
``translations``  + every joint-origin translation on the chain (``<joint>.x|y|z``), preset
                  ``translations``
``offsets``       + every joint zero offset (``<joint>.offset``), preset ``offsets``
``full``          + every origin rotation (``<joint>.rx|ry|rz``), preset ``full``
================  ==================================================================================

The presets list every parameter on the chain (fixed joints included); ``fit_geometry`` finds
which the training postures determine (pivoted QR) and moves only those. Each joint model is
fitted twice:

* **plain**: no priors (maximum likelihood);
* **CV priors**: Gaussian priors per kind (``translation``, ``rotation``, ``offset``; none on
  ``base`` and ``marker``, which are far from zero and unknown) with the standard deviations
  chosen by ``--folds``-fold cross-validation over the *training* postures only: every
  combination of a small grid per kind (:data:`PRIOR_GRID`, "none" included) is fitted on the
  other folds and scored on each held-back fold; the lowest CV RMS wins. No test session is
  looked at to choose.

The model-comparison line is the plain models' CV RMS on the training session: what a user sees
before any held-out data. Outlier rejection is off by default (the protocol removes no posture;
``--outlier-threshold`` turns ``fit_geometry``'s robust rule on). Nothing is fitted on a test
session. Where the data comes from and the protocol: ``docs/real-data.md``.

Usage (from the repository root)::

    D=path/to/figaroh-examples/examples/tiago/data/calibration/mocap
    python examples/real/adaptkin_tiago.py $D/qualisys_2021-11-30_static_postures.csv \\
        $D/qualisys_2021-11-26_static_postures.csv \\
        $D/qualisys_2021-11-30-1403_static_postures.csv \\
        $D/qualisys_2021-11-30-1504_static_postures.csv \\
        --urdf figaroh-examples/examples/tiago/urdf/tiago_48_schunk.urdf

Options: ``--urdf`` (default: example-robot-data's ``tiago.urdf``), ``--tool-frame`` (default
``wrist_ft_tool_link``, as FIGAROH's driver), ``--point``, ``--models``, ``--folds``, ``--seed``
(fold assignment), ``--no-cv`` (plain fits only), ``--outlier-threshold``, ``--json``.
"""

from __future__ import annotations

import argparse
import importlib.metadata
import itertools
import json
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from adaptkin.calibration.geometric_fit import (
    FitSettings,
    GeometryFit,
    fit_geometry,
    identifiable_columns,
    predict,
)
from adaptkin.io.logs import MeasurementLog
from adaptkin.io.mocap import read_static_postures
from adaptkin.model.geometric_model import GeometricModel
from adaptkin.model.geometry_parameters import preset_names
from adaptkin.model.robot import Robot

MODELS = ("registration", "translations", "offsets", "full")
TOOL_FRAME = "wrist_ft_tool_link"
JOINTS = ("torso_lift_joint", *(f"arm_{k}_joint" for k in range(1, 8)))

#: Prior standard deviations tried per kind [m for translations, rad for rotations and the
#: revolute offsets; the torso's offset is in m and gets the same number]; None: no prior.
PRIOR_GRID: dict[str, tuple[float | None, ...]] = {
    "translation": (None, 10e-3, 3e-3, 1e-3, 0.3e-3),
    "rotation": (None, 30e-3, 10e-3, 3e-3, 1e-3),
    "offset": (None, 100e-3, 30e-3, 10e-3, 3e-3),
}
#: The joint-parameter kinds of each model (those that get a prior in the search).
MODEL_KINDS: dict[str, tuple[str, ...]] = {
    "registration": (),
    "translations": ("translation",),
    "offsets": ("translation", "offset"),
    "full": ("translation", "rotation", "offset"),
}


def default_urdf() -> Path:
    """example-robot-data's TIAGo (installed with adaptkin; no meshes needed)."""
    share = importlib.metadata.distribution("example-robot-data").locate_file(
        "cmeel.prefix/share/example-robot-data/robots"
    )
    return Path(str(share)) / "tiago_description" / "robots" / "tiago.urdf"


def model_names(robot: Robot, frame: str, model: str) -> list[str]:
    """Parameter names of a model class (module docstring), base and marker included."""
    if model == "registration":
        return [f"base.{a}" for a in ("x", "y", "z", "rx", "ry", "rz")] + [
            f"marker.{a}" for a in "xyz"
        ]
    return preset_names(robot, frame, model, base=True, marker=True)


def full_configurations(robot: Robot, log: MeasurementLog) -> np.ndarray:
    """The logged joints placed in full configurations (K, nq); the other joints neutral."""
    return robot.configurations(log.joints, log.q)


def settings_for(priors: Mapping[str, float | None] | None, outlier: float | None) -> FitSettings:
    """FitSettings with the given per-kind priors (None entries dropped) and outlier rule."""
    chosen = {k: v for k, v in (priors or {}).items() if v is not None}
    return FitSettings(priors=chosen or None, outlier_threshold=outlier)


def position_errors(geometry: GeometricModel, theta: np.ndarray, q: np.ndarray, x: np.ndarray):
    """Predicted minus measured point position (K, 3) [m]."""
    predicted, _, _ = predict(geometry, theta, q)
    return predicted - x


def summary(errors: np.ndarray) -> dict:
    """RMS of the error norm, per-axis RMS and max norm [mm], over measured postures."""
    e = errors[np.all(np.isfinite(errors), axis=1)] * 1e3
    norm = np.linalg.norm(e, axis=1)
    return {
        "n": int(len(e)),
        "rms_mm": float(np.sqrt(np.mean(norm**2))),
        "rms_xyz_mm": [float(v) for v in np.sqrt(np.mean(e**2, axis=0))],
        "max_mm": float(norm.max()),
    }


def posture_groups(test: MeasurementLog, train: MeasurementLog, tol=0.01, margin=0.05) -> dict:
    """Test postures by their relation to the training ones (as ``figaroh_tiago.py``)."""
    nearest = np.array([np.min(np.max(np.abs(train.q - q), axis=1)) for q in test.q])
    repeated = nearest < tol
    outside = np.any(
        (test.q < train.q.min(0) - margin) | (test.q > train.q.max(0) + margin), axis=1
    )
    return {"repeated": repeated, "new": ~repeated & ~outside, "out_of_range": outside & ~repeated}


def fold_indices(count: int, folds: int, seed: int = 0) -> list[np.ndarray]:
    """A seeded partition of ``range(count)`` into ``folds`` near-equal held-back sets."""
    order = np.random.default_rng(seed).permutation(count)
    return [np.sort(order[k::folds]) for k in range(folds)]


def rank_at(geometry: GeometricModel, theta: np.ndarray, q: np.ndarray, rcond: float) -> int:
    """Columns identifiable (the same pivoted QR as ``fit_geometry``) at ``theta``."""
    _, _, Y = predict(geometry, theta, q)
    return len(identifiable_columns(Y[:, :3].reshape(-1, geometry.size), rcond)[0])


def cross_validated_errors(
    geometry: GeometricModel,
    q: np.ndarray,
    x: np.ndarray,
    settings: FitSettings,
    folds: Sequence[np.ndarray],
) -> np.ndarray:
    """Errors (K, 3) [m] of each posture predicted by the fit on the other folds."""
    errors = np.full_like(x, np.nan)
    for held in folds:
        train = np.ones(len(q), dtype=bool)
        train[held] = False
        fit = fit_geometry(geometry, q[train], x[train], settings=settings)
        errors[held] = position_errors(geometry, fit.theta, q[held], x[held])
    return errors


def cv_rms_mm(geometry, q, x, settings, folds) -> float:
    """CV RMS of the error norm [mm] (:func:`cross_validated_errors`)."""
    return summary(cross_validated_errors(geometry, q, x, settings, folds))["rms_mm"]


def prior_candidates(model: str, grid: Mapping[str, Sequence[float | None]] = PRIOR_GRID):
    """Every combination of the grid over the model's joint kinds (dicts kind -> sigma|None)."""
    kinds = MODEL_KINDS[model]
    for values in itertools.product(*(grid[k] for k in kinds)):
        yield dict(zip(kinds, values, strict=True))


@dataclass
class PriorChoice:
    """The outcome of the prior search: the chosen priors, their CV RMS, every score."""

    priors: dict[str, float | None]
    cv_rms_mm: float
    scores: list[tuple[dict[str, float | None], float]]


def choose_priors(
    geometry: GeometricModel,
    model: str,
    q: np.ndarray,
    x: np.ndarray,
    folds: Sequence[np.ndarray],
    outlier: float | None = None,
    grid: Mapping[str, Sequence[float | None]] = PRIOR_GRID,
) -> PriorChoice:
    """The per-kind priors of the grid with the lowest CV RMS on ``(q, x)`` (ties: the first,
    i.e. the weaker priors, since the grid lists "none" first and tighter values after)."""
    scores = []
    for priors in prior_candidates(model, grid):
        score = cv_rms_mm(geometry, q, x, settings_for(priors, outlier), folds)
        scores.append((priors, score))
    best = min(range(len(scores)), key=lambda k: scores[k][1])
    return PriorChoice(scores[best][0], scores[best][1], scores)


def describe_priors(priors: Mapping[str, float | None]) -> str:
    """``translation 1 mm, rotation none, ...`` (mm for translations, mrad otherwise)."""
    parts = []
    for kind, value in priors.items():
        unit, scale = ("mm", 1e3) if kind == "translation" else ("mrad", 1e3)
        parts.append(f"{kind} {'none' if value is None else f'{value * scale:g} {unit}'}")
    return ", ".join(parts) or "-"


def fit_entry(
    geometry: GeometricModel,
    q_train: np.ndarray,
    train: MeasurementLog,
    tests: dict[str, tuple[np.ndarray, MeasurementLog]],
    settings: FitSettings,
) -> tuple[GeometryFit, dict]:
    """Fit on the training postures; the figures on train and on each test session."""
    t0 = time.perf_counter()
    fit = fit_geometry(geometry, q_train, train.x, settings=settings)
    elapsed = time.perf_counter() - t0
    entry = {
        "n_params": geometry.size,
        "identified_at_start": len(fit.identified),
        "identified_at_fit": rank_at(geometry, fit.theta, q_train, settings.rcond),
        "condition": fit.condition,
        "iterations": fit.iterations,
        "excluded_training_postures": [int(k) for k in np.flatnonzero(~fit.keep)],
        "t_fit_s": elapsed,
        "train": summary(position_errors(geometry, fit.theta, q_train, train.x)),
        "test": {},
        "theta": dict(zip(geometry.names, fit.theta.tolist(), strict=True)),
    }
    for name, (q, log) in tests.items():
        errors = position_errors(geometry, fit.theta, q, log.x)
        entry["test"][name] = summary(errors)
        entry["test"][name]["groups"] = {
            k: summary(errors[m]) if m.any() else None
            for k, m in posture_groups(log, train).items()
        }
    return fit, entry


def run(
    robot: Robot,
    train: MeasurementLog,
    tests: dict[str, MeasurementLog],
    models: Sequence[str] = MODELS,
    frame: str = TOOL_FRAME,
    folds: int = 5,
    seed: int = 0,
    cv: bool = True,
    outlier: float | None = None,
    grid: Mapping[str, Sequence[float | None]] = PRIOR_GRID,
    echo=print,
) -> dict:
    """Every fit of the module docstring; returns the figures (and prints them via ``echo``)."""
    q_train = full_configurations(robot, train)
    q_tests = {n: (full_configurations(robot, log), log) for n, log in tests.items()}
    split = fold_indices(len(train), folds, seed)
    results: dict = {"models": {}, "comparison_cv_rms_mm": {}, "folds": folds, "seed": seed}
    for model in models:
        geometry = GeometricModel(robot, frame, model_names(robot, frame, model))
        variants = {"plain": settings_for(None, outlier)}
        t0 = time.perf_counter()
        cv_plain = cv_rms_mm(geometry, q_train, train.x, variants["plain"], split) if cv else None
        t_cv_plain = time.perf_counter() - t0
        choice, t_search = None, 0.0
        if cv and MODEL_KINDS[model]:
            t0 = time.perf_counter()
            choice = choose_priors(geometry, model, q_train, train.x, split, outlier, grid)
            t_search = time.perf_counter() - t0
            variants["cv priors"] = settings_for(choice.priors, outlier)
        for variant, settings in variants.items():
            _, entry = fit_entry(geometry, q_train, train, q_tests, settings)
            entry["model"], entry["variant"] = model, variant
            if variant == "plain":
                entry["cv_rms_mm"], entry["t_cv_s"] = cv_plain, t_cv_plain
            else:
                entry["priors"] = choice.priors
                entry["cv_rms_mm"], entry["t_cv_s"] = choice.cv_rms_mm, t_search
                entry["prior_scores"] = [{"priors": p, "cv_rms_mm": s} for p, s in choice.scores]
            results["models"][f"{model} / {variant}"] = entry
            echo(
                f"  fitted {model:12s} {variant:9s}: {entry['n_params']} parameters, "
                f"identified {entry['identified_at_start']} at the start / "
                f"{entry['identified_at_fit']} at the fit, {entry['iterations']} steps, "
                f"{entry['t_fit_s']:.2f} s"
                + (
                    f"; CV {entry['cv_rms_mm']:.2f} mm ({entry['t_cv_s']:.1f} s"
                    + (f", {len(choice.scores)} prior sets" if variant != "plain" else "")
                    + ")"
                    if entry["cv_rms_mm"] is not None
                    else ""
                )
                + (f"; priors {describe_priors(entry['priors'])}" if variant != "plain" else "")
                + (
                    f"; excluded {entry['excluded_training_postures']}"
                    if entry["excluded_training_postures"]
                    else ""
                )
            )
        if model != "registration" and cv_plain is not None:
            results["comparison_cv_rms_mm"][model] = cv_plain
    return results


def print_tables(results: dict, names: Sequence[str], point: int, echo=print) -> None:
    """The RMS table, the model-comparison line and the per-group table."""
    echo(f"\nRMS position error of point {point} [mm] (norm; fitted on train only):")
    echo(
        f"{'model':26s} {'params':>6s} {'ident':>5s} {'CV':>6s} {'train':>6s} "
        + " ".join(f"{n[:15]:>15s}" for n in names)
        + "   fit [s]"
    )
    for key, e in results["models"].items():
        cv = "     -" if e["cv_rms_mm"] is None else f"{e['cv_rms_mm']:6.2f}"
        echo(
            f"{key:26s} {e['n_params']:6d} {e['identified_at_fit']:5d} {cv} "
            f"{e['train']['rms_mm']:6.2f} "
            + " ".join(f"{e['test'][n]['rms_mm']:15.2f}" for n in names)
            + f"   {e['t_fit_s']:6.2f}"
        )
    if results["comparison_cv_rms_mm"]:
        folds = results["folds"]
        line = ", ".join(f"{m} {v:.2f}" for m, v in results["comparison_cv_rms_mm"].items())
        best = min(results["comparison_cv_rms_mm"], key=results["comparison_cv_rms_mm"].get)
        echo(f"\nmodel comparison ({folds}-fold CV RMS on train, plain): {line} mm -> {best}")
    echo("\nheld-out max [mm] / RMS by posture group [mm] (repeated | new | out of range):")
    for key, e in results["models"].items():
        cells = []
        for n in names:
            t = e["test"][n]
            g = " | ".join(
                "   -" if t["groups"][k] is None else f"{t['groups'][k]['rms_mm']:4.2f}"
                for k in ("repeated", "new", "out_of_range")
            )
            cells.append(f"{n}: max {t['max_mm']:5.2f}, {g}")
        echo(f"{key:26s} " + ";  ".join(cells))


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("train", type=Path, help="training session (static-posture CSV)")
    parser.add_argument("test", type=Path, nargs="+", help="held-out session(s)")
    parser.add_argument("--urdf", type=Path, default=None, help="TIAGo URDF (default: ERD's)")
    parser.add_argument("--tool-frame", default=TOOL_FRAME)
    parser.add_argument("--point", type=int, default=1, help="tracked point (x<k>,y<k>,z<k>)")
    parser.add_argument("--models", default=",".join(MODELS), help=f"subset of {MODELS}")
    parser.add_argument("--folds", type=int, default=5, help="CV folds over training postures")
    parser.add_argument("--seed", type=int, default=0, help="fold assignment")
    parser.add_argument("--no-cv", action="store_true", help="plain fits only, no CV")
    parser.add_argument("--outlier-threshold", type=float, default=None, help="off if unset")
    parser.add_argument("--json", type=Path, default=None, help="write the figures here")
    args = parser.parse_args(argv)
    models = [m.strip() for m in args.models.split(",") if m.strip()]
    unknown = [m for m in models if m not in MODELS]
    if unknown:
        parser.error(f"unknown models {unknown}; valid: {MODELS}")
    if args.folds < 2:
        parser.error("--folds must be at least 2")

    import pinocchio as pin

    start = time.perf_counter()
    urdf = args.urdf or default_urdf()
    robot = Robot.from_urdf(urdf)
    train = read_static_postures(args.train, point=args.point, joints=JOINTS)
    names = [p.stem.removeprefix("qualisys_").removesuffix("_static_postures") for p in args.test]
    tests = {
        n: read_static_postures(p, point=args.point, joints=JOINTS)
        for n, p in zip(names, args.test, strict=True)
    }
    print(
        f"adaptkin {importlib.metadata.version('adaptkin')}, Pinocchio {pin.__version__}; "
        f"URDF {urdf.name}; tool frame {args.tool_frame}; point {args.point}; "
        f"outlier rule {'off' if args.outlier_threshold is None else args.outlier_threshold}"
    )
    print(f"train {args.train.name}: {len(train)} postures; {args.folds}-fold CV, seed {args.seed}")
    for name, log in tests.items():
        counts = ", ".join(f"{k} {int(v.sum())}" for k, v in posture_groups(log, train).items())
        print(f"test  {name}: {len(log)} postures ({counts})")
    # warm-up: the first fit pays the compiled kernels' loading
    warm = GeometricModel(robot, args.tool_frame, model_names(robot, args.tool_frame, "full"))
    fit_geometry(warm, full_configurations(robot, train), train.x)
    results = run(
        robot, train, tests, models, args.tool_frame, args.folds, args.seed,
        not args.no_cv, args.outlier_threshold,
    )  # fmt: skip
    results.update(
        train=str(args.train), tests=[str(p) for p in args.test], urdf=str(urdf),
        wall_s=time.perf_counter() - start,
    )  # fmt: skip
    print_tables(results, names, args.point)
    print(f"\nwall time {results['wall_s']:.1f} s")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(results, indent=1))
        print(f"wrote {args.json}")
    return results


if __name__ == "__main__":
    main()
