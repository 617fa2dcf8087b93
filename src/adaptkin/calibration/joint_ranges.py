"""The joint ranges a calibration was learned on, and where it is used beyond them.

A calibration determines what the training motion excites: a URDF calibrated while only 3 of 6
joints moved predicts nothing about the others' origins, and a validation (or use) that moves
them may err by millimetres without any warning from the fit. :func:`joint_ranges` records each
joint's range over a set of configurations; :func:`range_warnings` names the joints a later set
moves beyond the learned range, by more than ``max(margin, 10 % of the learned span)`` [rad or m],
and those the training never moved (span below ``still``). :func:`limit_excursions` finds where a
run (a simulation: the velocity-level controller knows no joint limits) left the URDF's
position limits, which a real arm would not.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from adaptkin.model.robot import Robot

__all__ = ["joint_ranges", "limit_excursions", "limit_lines", "limit_warnings", "range_warnings"]


def joint_ranges(names: Sequence[str], values: np.ndarray) -> dict[str, tuple[float, float]]:
    """``{joint: (min, max)}`` over the rows of ``values`` (K, len(names)) [rad or m]; NaN
    entries (missing samples) are ignored, a column without a finite value is left out."""
    values = np.asarray(values, dtype=float)
    out = {}
    for k, name in enumerate(names):
        column = values[:, k][np.isfinite(values[:, k])]
        if column.size:
            out[name] = (float(column.min()), float(column.max()))
    return out


def range_warnings(
    learned: dict[str, tuple[float, float]],
    used: dict[str, tuple[float, float]],
    margin: float = 0.05,
    still: float = 0.01,
) -> list[str]:
    """One line per joint that ``used`` moves outside ``learned`` (beyond its tolerance).

    Args:
        learned: Ranges of the training data, from :func:`joint_ranges`.
        used: Ranges of the validation data or of the intended use.
        margin: Smallest tolerance [rad or m]; a joint's is ``max(margin, 0.1 * span)``.
        still: A learned span below this counts as a joint that did not move [rad or m].

    Returns:
        Lines like ``"wrist_1_joint: used over [-1.20, 0.80], learned over [-0.30, 0.40]"``,
        ``" (it did not move during calibration)"`` appended when it did not; empty if none.
    """
    lines = []
    for name, (lo, hi) in used.items():
        if name not in learned:
            lines.append(f"{name}: used over [{lo:.2f}, {hi:.2f}], not in the training data")
            continue
        a, b = learned[name]
        tolerance = max(margin, 0.1 * (b - a))
        if lo < a - tolerance or hi > b + tolerance:
            line = f"{name}: used over [{lo:.2f}, {hi:.2f}], learned over [{a:.2f}, {b:.2f}]"
            if b - a < still:
                line += " (it did not move during calibration)"
            lines.append(line)
    return lines


def limit_excursions(
    robot: Robot, configurations: np.ndarray, tolerance: float = 1e-6
) -> dict[str, dict[str, list[float]]]:
    """The joints whose positions in ``configurations`` (K, nq) leave their URDF limits.

    Only one-coordinate joints (revolute, prismatic) with a usable range (``upper > lower``)
    are checked; continuous joints have none.

    Returns:
        ``{joint: {"reached": [min, max], "limits": [lower, upper]}}`` [rad or m], for each
        joint below ``lower - tolerance`` or above ``upper + tolerance`` somewhere.
    """
    model, q = robot.model, np.asarray(configurations, dtype=float)
    out = {}
    for name in robot.one_dof_joint_names:
        joint = model.joints[robot.joint_id(name)]
        if joint.nq != 1:
            continue
        i = joint.idx_q
        lower, upper = float(model.lowerPositionLimit[i]), float(model.upperPositionLimit[i])
        if not upper > lower or not (np.isfinite(lower) and np.isfinite(upper)):
            continue
        lo, hi = float(np.nanmin(q[:, i])), float(np.nanmax(q[:, i]))
        if lo < lower - tolerance or hi > upper + tolerance:
            out[name] = {"reached": [lo, hi], "limits": [lower, upper]}
    return out


def limit_lines(excursions: dict[str, dict[str, list[float]]]) -> list[str]:
    """One line per joint of :func:`limit_excursions`."""
    return [
        f"{name}: reached [{v['reached'][0]:.2f}, {v['reached'][1]:.2f}], URDF limits "
        f"[{v['limits'][0]:.2f}, {v['limits'][1]:.2f}]"
        for name, v in excursions.items()
    ]


def limit_warnings(excursions: dict[str, dict[str, list[float]]]) -> list[str]:
    """The console warnings of a simulated run's :func:`limit_excursions` (the simulated
    controller knows no limits; a real arm stops at them)."""
    return [f"WARNING: the run left the URDF joint limits (a real arm stops): {line}"
            for line in limit_lines(excursions)]  # fmt: skip
