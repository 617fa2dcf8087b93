r"""Whether a cross-validation's score rests on a few observations, and which
(:func:`adaptkin.calibration.prior_choice.choose_prior`'s note).

With interleaved folds over ``K`` independent observations (static postures) the pooled
held-out mean squared error is a sum of ``K`` terms ``|x_model - x|^2``. For Gaussian errors the
worst ``n = ceil(K / 10)`` of them (:data:`DOMINANT_SHARE`) carry about 28 % of the sum, and more
than half (:data:`DOMINATED`) in fewer than one session in a thousand
(``tests/calibration/test_cv_dominance.py`` draws it). When they carry more, the score, and the
prior scale it chooses, rests on those few observations. Typically they are postures alone in
their region of joint space: a fold without them extrapolates to them, so what the score
compares there is how each prior scale's fit extrapolates, while the final fit has them. The
note names them, by row of the cross-validated observations (the log's rows, decimated to at
most ``max_cv``), with their held-out error [mm] and the chain joints on which each lies
outside the range of all the others by more than :data:`RANGE_MARGIN` [rad or m]: where more
postures would decide the choice on more than them (``adaptkin plan --given`` designs those
that add most to the session, :mod:`adaptkin.calibration.posture_plan`). Blocked folds (a
motion log) are not judged: their neighbouring samples are not independent.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from adaptkin.calibration.geometric_cross_validation import CrossValidation

__all__ = ["DOMINANT_SHARE", "DOMINATED", "RANGE_MARGIN", "dominance_note", "dominant"]

#: The fraction of the observations (rounded up) whose share of the squared error is judged.
DOMINANT_SHARE = 0.1

#: Above this share of the pooled squared error, the worst observations dominate the score.
DOMINATED = 0.5

#: A joint value is outside the others' range when beyond it by more than this [rad or m].
RANGE_MARGIN = 0.05


def dominant(cv: CrossValidation) -> tuple[np.ndarray, np.ndarray, float]:
    """``(rows, squared errors [m^2], share)``: the worst ``ceil(DOMINANT_SHARE * K)``
    held-out observations of an interleaved cross-validation, worst first, and the share of
    the pooled squared error they carry; empty and 0 when the folds are blocked, the indices
    unknown or the error zero."""
    empty = (np.zeros(0, dtype=int), np.zeros(0), 0.0)
    if cv.kind != "interleaved" or not cv.held or len(cv.held) != len(cv.squares):
        return empty
    rows, squares = np.concatenate(cv.held), np.concatenate(cv.squares)
    total = float(np.sum(squares))
    if not total > 0.0:
        return empty
    n = int(np.ceil(DOMINANT_SHARE * len(squares)))
    worst = np.argsort(-squares, kind="stable")[:n]
    return rows[worst].astype(int), squares[worst], float(np.sum(squares[worst])) / total


def dominance_note(
    cv: CrossValidation,
    scale: float | None,
    q: np.ndarray,
    joints: Sequence[tuple[str, int, str]],
) -> str | None:
    """The note (module docstring) on the cross-validation ``cv`` of the chosen prior ``scale``
    over the configurations ``q`` (K, nq), naming for each dominant row the ``joints``
    (``(name, index in q, unit)``) where it lies outside the others' range; None when the worst
    observations carry no more than :data:`DOMINATED` of the squared error."""
    rows, squares, share = dominant(cv)
    if share <= DOMINATED:
        return None
    cells = []
    for row, square in zip(rows, squares, strict=True):
        others = np.delete(q, row, axis=0)
        outside = []
        for name, i, unit in joints:
            lo, hi, value = float(others[:, i].min()), float(others[:, i].max()), float(q[row, i])
            if value < lo - RANGE_MARGIN or value > hi + RANGE_MARGIN:
                outside.append(f"{name} {value:.2f} {unit}, the others [{lo:.2f}, {hi:.2f}]")
        where = f"; {'; '.join(outside)}" if outside else ""
        cells.append(f"row {row} ({np.sqrt(square) * 1e3:.3g} mm{where})")
    name = "none" if scale is None else f"{scale:g}"
    total = sum(len(s) for s in cv.squares)
    return (
        f"the cross-validation that chose prior scale {name} rests on {len(rows)} of {total} "
        f"observations, which carry {share * 100:.0f} % of its squared error (about 28 % for "
        f"Gaussian errors): {', '.join(cells)}; a fold without such a "
        "posture extrapolates to it, so the choice says how each scale extrapolates there: "
        "postures around them (adaptkin plan --given THIS_LOG --postures N designs those that "
        "add most), or another session choosing the prior (identify --prior-log OTHER.csv), "
        "decide it on more than these"
    )
