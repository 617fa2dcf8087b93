"""Why adaptkin's full model and FIGAROH's ``full_params`` differ held out on the TIAGo postures.

The checks behind the findings of ``docs/real-data.md`` (section "adaptkin's figures"), on the
protocol's split (fit on ``TRAIN``, score on the first ``TEST``; the held-out session is looked
at here *to explain*, not to choose anything):

1. **FIGAROH's parameter set inside adaptkin.** FIGAROH's fitted ``full_params`` names (read from
   the ``--json`` that ``figaroh_tiago.py`` writes) mapped to adaptkin's: ``d_p<a>_<joint>``
   (joint frame) to the parent-frame translation along the same axis, ``d_phi<a>_<joint>`` to
   ``<joint>.r<a>`` (both right perturbations in the joint frame), base and marker as they are.
   Fitted by ``fit_geometry``, it must give FIGAROH's figures (same model, other solver).
2. **What the full preset adds**: each moving-joint parameter not in that set, added alone; the
   ones that add a direction the fit moves (one more fitted column) are the extra identifiable
   directions, printed with their fitted value and held-out RMS.
3. **Rank reported and at the fit**: ``fit_geometry``'s identified columns (analysed after the
   base and the marker are registered, and again at the solution) beside the rank of the
   pivoted QR at the solution, and the number of columns it fitted.
4. **Other remedies**, scored the same way: the library's ``PRIOR_SIGMAS``; the CV-chosen priors
   on the moving joints' parameters only (no fixed joints, no origin rz); a larger ``rcond``;
   backward elimination of the parameters with ``|theta| / std < 2`` from FIGAROH's set plus the
   three extra directions.
5. ``--grid``: every prior set of ``adaptkin_tiago.PRIOR_GRID`` on the full preset, its 5-fold CV
   RMS on train and its held-out RMS, and their correlation (slow: about 2 min).

Usage::

    python examples/real/figaroh_tiago.py TRAIN TEST ... --urdf U --json out/figaroh.json
    python examples/real/adaptkin_tiago_diagnostics.py TRAIN TEST --urdf U \\
        --figaroh-json out/figaroh.json [--grid]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import adaptkin_tiago as A  # noqa: E402

from adaptkin.calibration.geometric_fit import PRIOR_SIGMAS, FitSettings, fit_geometry  # noqa: E402
from adaptkin.io.mocap import read_static_postures  # noqa: E402
from adaptkin.model.geometric_model import GeometricModel  # noqa: E402
from adaptkin.model.geometry_parameters import chain_joints  # noqa: E402
from adaptkin.model.robot import Robot  # noqa: E402


def figaroh_names(
    geometry: GeometricModel, figaroh_params: list[str], frames: list[str] | None = None
) -> list[str]:
    """FIGAROH's parameter names as adaptkin names (module docstring, point 1; the joint offsets
    ``offsetR<a>_<joint>`` of its ``joint_offset`` level as ``<joint>.offset``), then adaptkin's
    names for FIGAROH's base and tool frames: ``frames``, by default the TIAGo registration's
    (base and marker)."""
    out = []
    for name in figaroh_params:
        if name.startswith(("base_", "pEE", "phiEE")):
            continue
        if name.startswith("offset"):  # "offsetRZ_arm_2_joint": the joint's zero offset
            out.append(f"{name.split('_', 1)[1]}.offset")
            continue
        kind, joint = name[2:].split("_", 1)  # "px_arm_2_joint" -> ("px", "arm_2_joint")
        axis = kind[-1]
        if kind.startswith("phi"):
            out.append(f"{joint}.r{axis}")
            continue
        direction = geometry._origins[joint].rotation[:, "xyz".index(axis)]
        j = int(np.argmax(np.abs(direction)))
        if abs(direction[j]) < 1 - 1e-9:
            raise ValueError(f"{name}: joint-frame axis not along a parent axis ({direction})")
        out.append(f"{joint}.{'xyz'[j]}")
    if frames is None:
        frames = A.model_names(geometry.robot, geometry.frame, "registration")
    return out + list(frames)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("train", type=Path)
    parser.add_argument("test", type=Path)
    parser.add_argument("--urdf", type=Path, default=None)
    parser.add_argument("--tool-frame", default=A.TOOL_FRAME)
    parser.add_argument("--figaroh-json", type=Path, required=True)
    parser.add_argument("--grid", action="store_true", help="CV vs held-out over the prior grid")
    args = parser.parse_args(argv)
    robot = Robot.from_urdf(args.urdf or A.default_urdf())
    frame = args.tool_frame
    train = read_static_postures(args.train, joints=A.JOINTS)
    test = read_static_postures(args.test, joints=A.JOINTS)
    q_train, q_test = A.full_configurations(robot, train), A.full_configurations(robot, test)
    folds = A.fold_indices(len(train), 5, 0)
    plain = FitSettings(outlier_threshold=None)

    def show(label, geometry, settings=plain, cv=True):
        t0 = time.perf_counter()
        fit = fit_geometry(geometry, q_train, train.x, settings=settings)
        elapsed = time.perf_counter() - t0
        held = A.summary(A.position_errors(geometry, fit.theta, q_test, test.x))["rms_mm"]
        score = A.cv_rms_mm(geometry, q_train, train.x, settings, folds) if cv else float("nan")
        rank = A.rank_at(geometry, fit.theta, q_train, settings.rcond)
        print(
            f"{label:46s} p {geometry.size:3d}  ident {len(fit.identified):2d}  fit {rank:2d}  "
            f"fitted {len(fit.fitted):2d}  "
            f"train {fit.rms * 1e3:5.2f}  CV {score:5.2f}  held-out {held:5.2f} mm  "
            f"({fit.iterations} steps, {elapsed:.2f} s)"
        )
        return fit, held

    full_names = A.model_names(robot, frame, "full")
    full = GeometricModel(robot, frame, full_names)
    figaroh = json.loads(args.figaroh_json.read_text())["models"]["full_params"]["params"]
    f30_names = figaroh_names(full, list(figaroh))
    f30 = GeometricModel(robot, frame, f30_names)
    print(f"URDF {Path(robot.urdf_path).name}; FIGAROH's full_params as adaptkin names:")
    print("  " + ", ".join(f30_names))
    print("\nparameters, identified (reported) / rank at the fit / fitted, RMS [mm]:")
    _, base_held = show("FIGAROH's set, fitted by adaptkin", f30)
    show("adaptkin full preset", full)
    moving_joints = {j.name for j in chain_joints(robot, frame) if j.moving}
    moving = [n for n in full_names if n.split(".")[0] in moving_joints]
    registration = A.model_names(robot, frame, "registration")
    minimal = [n for n in moving if not n.endswith(".rz")] + registration
    moving_only = GeometricModel(robot, frame, minimal)
    show("full, moving joints only, no origin rz", moving_only)
    tilt = {f"{j}.{a}" for j in ("arm_7_joint", "arm_tool_joint", "wrist_ft_joint",
                                  "wrist_tool_joint") for a in ("rx", "ry")}  # fmt: skip
    show(
        "full minus the tool tilt (rx, ry of arm_7 and below)",
        GeometricModel(robot, frame, [n for n in full_names if n not in tilt]),
    )
    print("\nFIGAROH's set + one parameter (those that add a direction the fit moves):")
    for extra in moving:
        if extra in f30_names:
            continue
        geometry = GeometricModel(robot, frame, [*f30_names, extra])
        fit = fit_geometry(geometry, q_train, train.x, settings=plain)
        if len(fit.fitted) <= len(f30_names):
            continue  # not a new direction (a duplicate of one in the set)
        held = A.summary(A.position_errors(geometry, fit.theta, q_test, test.x))["rms_mm"]
        value = fit.theta[geometry.names.index(extra)]
        print(
            f"  + {extra:22s} value {value * 1e3:9.1f} mrad|mm   train {fit.rms * 1e3:5.2f}  "
            f"held-out {held:5.2f} mm ({held - base_held:+.2f})  ({fit.iterations} steps)"
        )
    print("\nother remedies (full preset unless said):")
    show("priors PRIOR_SIGMAS", full, FitSettings(priors=PRIOR_SIGMAS, outlier_threshold=None))
    chosen = FitSettings(priors={"translation": 10e-3, "rotation": 10e-3}, outlier_threshold=None)
    show("priors 10 mm, 10 mrad (the CV choice)", full, chosen)
    show("  same, moving joints only, no origin rz", moving_only, chosen)
    for rcond in (1e-4, 1e-3, 3e-3, 1e-2, 3e-2):
        show(f"rcond {rcond:g}", full, FitSettings(rcond=rcond, outlier_threshold=None))
    extra = ["arm_1_joint.rx", "arm_6_joint.offset", "arm_7_joint.rx"]
    kept = [n for n in f30_names if n not in registration] + extra + registration
    while True:
        geometry = GeometricModel(robot, frame, kept)
        fit = fit_geometry(geometry, q_train, train.x, settings=plain)
        t = {
            n: abs(v) / s
            for n, v, s in zip(geometry.names, fit.theta, fit.std, strict=True)
            if n not in registration
        }
        weakest = min(t, key=t.get)
        if t[weakest] >= 2.0:
            break
        kept.remove(weakest)
    show("FIGAROH's set + 3, backward |theta|/std >= 2", geometry)
    if args.grid:
        print("\nprior grid on the full preset: CV on train vs held-out [mm]")
        rows = []
        for priors in A.prior_candidates("full"):
            settings = A.settings_for(priors, None)
            fit = fit_geometry(full, q_train, train.x, settings=settings)
            held = A.summary(A.position_errors(full, fit.theta, q_test, test.x))["rms_mm"]
            rows.append((priors, A.cv_rms_mm(full, q_train, train.x, settings, folds), held))
        cv, held = np.array([r[1] for r in rows]), np.array([r[2] for r in rows])
        best = (("lowest CV", int(np.argmin(cv))), ("lowest held-out", int(np.argmin(held))))
        for label, k in best:
            print(f"  {label:16s} {A.describe_priors(rows[k][0]):55s} CV {cv[k]:5.2f}  "
                  f"held-out {held[k]:5.2f}")  # fmt: skip
        print(f"  correlation of CV and held-out over {len(rows)} prior sets: "
              f"{np.corrcoef(cv, held)[0, 1]:+.2f}")  # fmt: skip


if __name__ == "__main__":
    main()
