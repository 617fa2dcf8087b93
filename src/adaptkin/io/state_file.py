"""Saved states as ``.npz`` files: dicts of numpy arrays, exact floats, no pickles."""

from __future__ import annotations

import zipfile
from pathlib import Path

import numpy as np

from adaptkin.exceptions import StateFileError

__all__ = ["read_state_file", "write_state_file"]


def write_state_file(path: str | Path, state: dict[str, np.ndarray]) -> Path:
    """Write ``state`` to ``path`` (parents created) with ``np.savez``; returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "wb") as handle:
        np.savez(handle, **state)  # type: ignore[arg-type]
    return path


def read_state_file(path: str | Path, required: tuple[str, ...] = ()) -> dict[str, np.ndarray]:
    """Read a file written by :func:`write_state_file`.

    Args:
        path: The ``.npz`` file.
        required: Keys it must hold.

    Raises:
        StateFileError: The file is missing, truncated or not an ``.npz`` of arrays, or lacks a
            required key.
    """
    try:
        with np.load(path, allow_pickle=False) as data:
            state = {key: data[key] for key in data.files}
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as error:
        raise StateFileError(str(path), str(error)) from None
    missing = [key for key in required if key not in state]
    if missing:
        raise StateFileError(str(path), f"not a saved controller state (no {', '.join(missing)})")
    return state
