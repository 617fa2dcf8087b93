r"""Which prior strength the training postures choose, by four criteria, and what it gives held out.

On the TIAGo motion-capture postures (docs/real-data.md), for each training session given with
``--train`` (default: each session in turn, the others held out), the full model (base and
marker estimated) is fitted by :func:`adaptkin.calibration.geometric_fit.fit_geometry` at each
prior scale of :data:`adaptkin.calibration.geometric_identification.PRIOR_SCALES` (``sigma_kind
= scale * PRIOR_SIGMAS[kind]``), and each scale is scored by criteria that use the training
session only:

- ``cv5``: 5-fold cross-validated position RMS, interleaved folds (the library's default rule,
  :func:`~adaptkin.calibration.geometric_identification.cross_validated_rms`);
- ``loo``: leave-one-posture-out RMS (each fold fit has all postures but one, so it is not
  biased towards strong priors by smaller fold fits);
- ``blocked``: 5-fold RMS with folds = k-means clusters of the postures in joint space (each
  fold a region the others do not cover: a score of extrapolation, Roberts et al. 2017,
  "Cross-validation strategies for data with temporal, spatial, hierarchical, or phylogenetic
  structure", Ecography 40);
- ``evidence``: the Laplace approximation of the log marginal likelihood (MacKay 1992, "Bayesian
  interpolation", Neural Computation 4), over the identified columns ``I`` at the fit
  ``theta*`` with the residual noise ``s^2 = r^T r / (n - gamma)``, ``gamma = tr((J^T J / s^2 +
  P)^-1 J^T J / s^2)`` (iterated), ``P = diag(1 / sigma_j^2)`` (0 for base and marker):

  .. math:: \log Z = -\frac{r^T r}{2 s^2} - \tfrac12 \sum_j P_j \theta_j^{*2}
            - \tfrac12 \log\det(J_I^T J_I / s^2 + P) - \sum_{j: P_j > 0} \log \sigma_j
            - \tfrac{n}{2} \log s^2 + \text{const}

  (highest wins; no value for the improper "no prior").

Printed per scale: the criteria, the fitted columns and the held-out RMS [mm] on every other
session, then each criterion's choice and the mean held-out RMS it leads to. Nothing here is
used by the library; it documents why the default rule is what it is.

Usage: ``python examples/real/prior_choice_tiago.py URDF SESSION.log.csv ... [--train NAME]``
with the logs of ``tiago_session_to_log.py``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from scipy.cluster.vq import kmeans2

from adaptkin.calibration.geometric_fit import PRIOR_SIGMAS, FitSettings, fit_geometry, predict
from adaptkin.calibration.geometric_identification import PRIOR_SCALES, log_arrays
from adaptkin.io.logs import read_log
from adaptkin.model.geometric_model import GeometricModel
from adaptkin.model.geometry_parameters import preset_names
from adaptkin.model.robot import Robot

FRAME = "wrist_ft_tool_link"


def priors(scale: float | None) -> dict[str, float] | None:
    return None if scale is None else {k: scale * v for k, v in PRIOR_SIGMAS.items()}


def rms_mm(geometry: GeometricModel, theta: np.ndarray, q: np.ndarray, x: np.ndarray) -> float:
    x_model, _, _ = predict(geometry, theta, q)
    return float(np.sqrt(np.mean(np.sum((x_model - x) ** 2, axis=1))) * 1e3)


def folds_of(kind: str, joints: np.ndarray) -> list[np.ndarray]:
    """Held-out index sets of a criterion (module docstring)."""
    K = len(joints)
    if kind == "loo":
        return [np.array([k]) for k in range(K)]
    if kind == "blocked":
        z = (joints - joints.mean(0)) / np.maximum(joints.std(0), 1e-9)
        labels = kmeans2(z, 5, seed=0, minit="++")[1]
        return [np.flatnonzero(labels == c) for c in range(5) if np.any(labels == c)]
    return [np.arange(K)[k::5] for k in range(5)]


def cv_mm(geometry, q, x, settings, folds) -> float:  # type: ignore[no-untyped-def]
    squares = []
    for held in folds:
        train = np.setdiff1d(np.arange(len(q)), held)
        theta = fit_geometry(geometry, q[train], x[train], None, settings).theta
        x_model, _, _ = predict(geometry, theta, q[held])
        squares.append(np.sum((x_model - x[held]) ** 2, axis=1))
    return float(np.sqrt(np.mean(np.concatenate(squares))) * 1e3)


def evidence(geometry, fit, q, x, scale) -> float:  # type: ignore[no-untyped-def]
    """Laplace log evidence of the module docstring (nan without priors)."""
    if scale is None:
        return float("nan")
    x_model, _, Y = predict(geometry, fit.theta, q)
    cols = fit.identified
    r = (x - x_model).ravel()
    J = Y[:, :3, :].reshape(-1, geometry.size)[:, cols]
    sig = np.array([priors(scale).get(geometry.parameters[k].kind, np.inf) for k in cols])
    P = np.where(np.isfinite(sig), 1.0 / sig**2, 0.0)
    s2 = r @ r / (r.size - len(fit.fitted))
    for _ in range(5):
        H = J.T @ J / s2
        gamma = float(np.trace(np.linalg.solve(H + np.diag(P), H)))
        s2 = r @ r / (r.size - gamma)
    logdet = np.linalg.slogdet(J.T @ J / s2 + np.diag(P))[1]
    return float(
        -(r @ r) / (2 * s2) - 0.5 * np.sum(P * fit.theta[cols] ** 2) - 0.5 * logdet
        - np.sum(np.log(sig[np.isfinite(sig)])) - r.size / 2 * np.log(s2)
    )  # fmt: skip


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("urdf", type=Path)
    parser.add_argument("logs", type=Path, nargs="+", help="session logs (tiago_session_to_log)")
    parser.add_argument("--train", action="append", help="training session name (repeatable)")
    parser.add_argument("--model", default="full")
    args = parser.parse_args(argv)
    robot = Robot.from_urdf(args.urdf)
    logs = {p.name.split("_static")[0]: read_log(p, robot=robot) for p in args.logs}
    geometry = GeometricModel(robot, FRAME, preset_names(robot, FRAME, args.model, True, True))
    criteria = ("cv5", "loo", "blocked", "evidence")
    for train in args.train or list(logs):
        log = logs[train]
        q, x, _ = log_arrays(robot, log)
        joints = log.q[log.measured]
        tests = {k: log_arrays(robot, v)[:2] for k, v in logs.items() if k != train}
        print(f"train {train} ({len(q)} postures), {args.model}; held out: {', '.join(tests)}")
        rows = []
        for scale in PRIOR_SCALES:
            settings = FitSettings(priors=priors(scale))
            fit = fit_geometry(geometry, q, x, None, settings)
            score = {c: cv_mm(geometry, q, x, settings, folds_of(c, joints)) for c in criteria[:3]}
            score["evidence"] = evidence(geometry, fit, q, x, scale)
            held = [rms_mm(geometry, fit.theta, qt, xt) for qt, xt in tests.values()]
            rows.append((scale, score, held))
            print(
                f"  scale {scale!s:5}: cv5 {score['cv5']:.2f} loo {score['loo']:.2f} blocked "
                f"{score['blocked']:.2f} evidence {score['evidence']:8.1f} | fitted "
                f"{len(fit.fitted)}/{len(fit.identified)} | held out "
                f"{' '.join(f'{h:.2f}' for h in held)} (mean {np.mean(held):.2f})",
                flush=True,
            )
        for c in criteria:
            if c == "evidence":
                best = max((r for r in rows if r[0] is not None), key=lambda r: r[1][c])
            else:
                best = min(rows, key=lambda r: r[1][c])
            print(f"  {c:8s} chooses {best[0]!s:5}: held-out mean {np.mean(best[2]):.2f} mm")
        oracle = min(rows, key=lambda r: np.mean(r[2]))
        print(f"  (best held out: scale {oracle[0]}, mean {np.mean(oracle[2]):.2f} mm)")


if __name__ == "__main__":
    main()
