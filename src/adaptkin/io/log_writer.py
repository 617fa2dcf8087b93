"""Writing measurement logs row by row as samples come (:class:`LogWriter`); the format is that
of :mod:`adaptkin.io.logs`."""

from __future__ import annotations

import io
import math
import os
from collections.abc import Iterable, Sequence
from pathlib import Path

import numpy as np

from adaptkin.exceptions import InvalidArgument
from adaptkin.model.task import TASK_AXES

__all__ = ["LogWriter"]


def _cell(value: float) -> str:
    value = float(value)
    return "" if math.isnan(value) else repr(value)


class LogWriter:
    """Append samples to a CSV log as they come, flushed after every row.

    After :meth:`append` returns, the row is in the operating system's buffers, so a crash of the
    calling process (even ``SIGKILL``) loses at most the sample being written. With
    ``fsync=True`` every row is also forced to disk (survives a power cut; slower).

    Args:
        path: File to create (overwritten if it exists).
        joints: Joint column names (URDF joint names).
        axes: Measurement columns, e.g. ``("x", "y", "z")``.
        flush: Flush after every row.
        fsync: Also ``os.fsync`` after every row.
    """

    def __init__(
        self,
        path: str | Path,
        joints: Sequence[str],
        axes: Sequence[str] = ("x", "y", "z"),
        flush: bool = True,
        fsync: bool = False,
    ) -> None:
        self.path = Path(path)
        self.joints = tuple(joints)
        self.axes = tuple(axes)
        if not self.joints:
            raise InvalidArgument("joints", "a log needs at least one joint column")
        for axis in self.axes:
            if axis not in TASK_AXES:
                raise InvalidArgument("axes", f"unknown axis {axis!r}; valid: {TASK_AXES}")
        clash = set(self.joints) & ({"t"} | set(TASK_AXES))
        if clash or len(set(self.joints)) != len(self.joints):
            raise InvalidArgument("joints", f"joint names repeat or clash with columns: {clash}")
        self.flush, self.fsync = flush, fsync
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file: io.TextIOWrapper | None = open(self.path, "w", newline="")  # noqa: SIM115
        self._file.write(",".join(["t", *self.joints, *self.axes]) + "\n")
        self._sync()
        self.rows = 0

    def _sync(self) -> None:
        if self._file is None:
            return
        if self.flush or self.fsync:
            self._file.flush()
        if self.fsync:
            os.fsync(self._file.fileno())

    def append(self, t: float, q: Iterable[float], x: Iterable[float] | None) -> None:
        """Write one row: time [s], joint positions (n,), measurement (m,) or None if missing."""
        if self._file is None:
            raise InvalidArgument("LogWriter", f"{self.path} is closed")
        q = np.asarray(q, dtype=float).reshape(-1)
        if q.size != len(self.joints):
            raise InvalidArgument("q", f"expected {len(self.joints)} values, got {q.size}")
        values = np.full(len(self.axes), np.nan) if x is None else np.asarray(x, dtype=float)
        if values.shape != (len(self.axes),):
            raise InvalidArgument("x", f"expected {len(self.axes)} values, got {values.shape}")
        cells = [repr(float(t)), *(repr(float(v)) for v in q), *(_cell(v) for v in values)]
        self._file.write(",".join(cells) + "\n")
        self.rows += 1
        self._sync()

    def close(self) -> None:
        """Flush and close the file (idempotent)."""
        if self._file is not None:
            self._file.flush()
            self._file.close()
            self._file = None

    def __enter__(self) -> LogWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
