"""Saving and restoring the typed state field by field: :func:`arrays_to_dict` and
:func:`arrays_from_dict` walk the fields of :class:`adaptkin._kernels.state.EstimatorArrays`,
:class:`~adaptkin._kernels.state.ControllerArrays` (and any such dataclass), with no per-field
code. Fields named ``scratch_*`` are not saved."""

from __future__ import annotations

from dataclasses import fields, is_dataclass
from typing import Any

import numpy as np

from .state import RING_ROWS, EstimatorArrays

__all__ = ["arrays_from_dict", "arrays_to_dict"]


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
            plan.append((arrays, f.name, saved))
