"""Saving and restoring the typed state field by field: :func:`arrays_to_dict` and
:func:`arrays_from_dict` walk the fields of :class:`adaptkin._kernels.state.EstimatorArrays`,
:class:`~adaptkin._kernels.state.ControllerArrays` (and any such dataclass), with no per-field
code. Fields named ``scratch_*`` are not saved. Restoring refuses NaN in any float field but
those where it means "empty" or "unknown" (:data:`NAN_FIELDS`) and infinities but where they are
valid values (:data:`INF_FIELDS`: unbounded projections, "no window yet")."""

from __future__ import annotations

from dataclasses import fields, is_dataclass
from typing import Any

import numpy as np

from .state import RING_ROWS, EstimatorArrays

__all__ = ["INF_FIELDS", "NAN_FIELDS", "arrays_from_dict", "arrays_to_dict"]

#: Float fields (or record fields) that may hold NaN: an empty stack slot's time, an unknown
#: ``sigma_min``.
NAN_FIELDS = frozenset({"stack_t", "sigma_min"})
#: Float fields that may hold infinities: bounds of the projection, the time of the last window
#: (``-inf`` before the first).
INF_FIELDS = frozenset({"lower", "upper", "window_last_t"})


def arrays_to_dict(arrays: Any, prefix: str = "") -> dict[str, np.ndarray]:
    """Every non-scratch field as ``{prefix + name: copy}``; nested dataclasses as
    ``prefix + name + "."``.

    The window ring is saved as its samples in order (``window_span = [0, length]``), so that
    two estimators holding the same samples in rings of other sizes save the same state.
    """
    out: dict[str, np.ndarray] = {}
    for f in fields(arrays):
        value = getattr(arrays, f.name)
        if is_dataclass(value):
            out.update(arrays_to_dict(value, f"{prefix}{f.name}."))
        elif not f.name.startswith("scratch_"):
            out[prefix + f.name] = np.array(value, copy=True)
    if isinstance(arrays, EstimatorArrays):
        start, length = (int(v) for v in arrays.window_span)
        ring = arrays.ring
        order = (start + np.arange(length)) % max(ring.shape[0], 1)
        out[prefix + "ring"] = ring[order].copy()
        out[prefix + "window_span"] = np.array([0, length], dtype=np.int64)
    return out


def arrays_from_dict(arrays: Any, state: dict[str, np.ndarray], prefix: str = "") -> list[str]:
    """Copy ``state`` into ``arrays`` field by field (the inverse of :func:`arrays_to_dict`).

    A field whose saved shape differs is replaced when it is the window ``ring`` (its rows grow
    with the sample rate) and reported otherwise.

    Returns:
        The problems found (missing keys, shapes or dtypes that differ); nothing is copied
        unless the list is empty.
    """
    problems: list[str] = []
    plan: list[tuple[Any, str, np.ndarray]] = []
    _plan(arrays, state, prefix, problems, plan)
    if not problems:
        for owner, name, value in plan:
            current = getattr(owner, name)
            if name == "ring":  # the saved samples, first, in a ring of room for them
                capacity = max(RING_ROWS, current.shape[0])
                while capacity < value.shape[0]:
                    capacity *= 2
                ring = np.zeros((capacity, current.shape[1]))
                ring[: value.shape[0]] = value
                owner.ring = ring
            else:
                current[...] = value
    return problems


def _plan(
    arrays: Any,
    state: dict[str, np.ndarray],
    prefix: str,
    problems: list[str],
    plan: list[tuple[Any, str, np.ndarray]],
) -> None:
    for f in fields(arrays):
        value = getattr(arrays, f.name)
        key = prefix + f.name
        if is_dataclass(value):
            _plan(value, state, key + ".", problems, plan)
            continue
        if f.name.startswith("scratch_"):
            continue
        if key not in state:
            problems.append(f"lacks {key!r}")
            continue
        saved = np.asarray(state[key])
        if saved.dtype != value.dtype:
            problems.append(f"{key} has dtype {saved.dtype}, expected {value.dtype}")
        elif saved.shape != value.shape and not (
            f.name == "ring" and saved.ndim == 2 and saved.shape[1] == value.shape[1]
        ):
            problems.append(f"{key} has shape {saved.shape}, expected {value.shape}")
        else:
            problem = _value_problem(key, f.name, saved)
            if problem:
                problems.append(problem)
            else:
                plan.append((arrays, f.name, saved))


def _value_problem(key: str, name: str, saved: np.ndarray) -> str:
    """Why the values of a field cannot be restored (NaN or infinity where none is valid)."""
    if saved.dtype.names:
        parts = [(f"{key}.{n}", n, saved[n]) for n in saved.dtype.names]
    else:
        parts = [(key, name, saved)]
    for label, field, values in parts:
        if values.dtype.kind != "f":
            continue
        if field not in NAN_FIELDS and np.isnan(values).any():
            return f"{label} holds NaN ({int(np.isnan(values).sum())} of {values.size} values)"
        if field not in INF_FIELDS and np.isinf(values).any():
            return f"{label} holds infinite values"
    return ""
