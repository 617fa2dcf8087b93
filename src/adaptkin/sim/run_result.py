"""The record of a run, and its stable ``run.npz`` schema.

Schema (K samples, m task axes, n active joints, nq configuration size, p parameters):

========================  ============  ======================================================
key                       shape         meaning [unit]
========================  ============  ======================================================
``t``                     (K,)          time [s]
``x``                     (K, m)        measured task-frame position [m] (orientation axes
                                        ``rx, ry, rz``: [rad])
``x_desired``             (K, m)        desired position [m, rad]
``e``                     (K, m)        tracking error ``x_desired - x`` [m, rad]
``tau``                   (K, n)        joint-velocity command [rad/s]
``q``                     (K, nq)       joint configuration [rad, m]
``phi_hat``               (K, p)        parameter estimate [m]
``phi_true``              (p,)          what the estimate should converge to [m]: the true
                                        values of the estimated parameters (for arms, of the
                                        base parameters' identifiable combinations,
                                        ``ArmSetup.beta_true``); NaN where unknown
``phi_initial``           (p,)          initial estimate [m]
``param_names``           (p,)          parameter names ``<joint>.<axis>``
``lambda_min``            (K,)          ``lambda_min(sum_i W_i^T W_i)`` of the history stack
                                        (or of the information sum)
``sigma_min``             (K,)          smallest singular value of ``Jhat`` [m/rad]
``axes``, ``joints``      (m,), (n,)    task axes and active joint names
``frame``                 ()            task frame name
``information``           ()            the estimator's learning term: ``"stack"`` (history
                                        stack) or ``"sum"`` (information sum); ``""`` unknown
========================  ============  ======================================================

Keys are only ever added, never renamed or removed.
"""

from __future__ import annotations

import zipfile
import zlib
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np

from adaptkin.exceptions import InvalidArgument

REQUIRED_KEYS = (
    "t",
    "x",
    "x_desired",
    "e",
    "tau",
    "q",
    "phi_hat",
    "phi_true",
    "phi_initial",
    "param_names",
    "lambda_min",
)


@dataclass
class RunResult:
    """Arrays of a finished run (see the module docstring for the schema)."""

    t: np.ndarray
    x: np.ndarray
    x_desired: np.ndarray
    e: np.ndarray
    tau: np.ndarray
    q: np.ndarray
    phi_hat: np.ndarray
    phi_true: np.ndarray
    phi_initial: np.ndarray
    param_names: list[str]
    lambda_min: np.ndarray
    sigma_min: np.ndarray
    axes: list[str] = field(default_factory=list)
    joints: list[str] = field(default_factory=list)
    frame: str = ""
    information: str = ""

    @property
    def phi_error(self) -> np.ndarray:
        """``phi_hat - phi_true`` (K, p) [m]."""
        return self.phi_hat - self.phi_true[None, :]

    @property
    def orientation_columns(self) -> np.ndarray:
        """Indices of the orientation axes (``rx, ry, rz``, [rad]) in ``e``; a run without
        ``axes`` counts as position only."""
        return np.array([k for k, a in enumerate(self.axes) if a.startswith("r")], dtype=int)

    @property
    def position_columns(self) -> np.ndarray:
        """Indices of the position axes (``x, y, z``, [m]) in ``e``."""
        rotation = set(self.orientation_columns.tolist())
        return np.array([k for k in range(self.e.shape[1]) if k not in rotation], dtype=int)

    @property
    def position_error_norm(self) -> np.ndarray | None:
        """``|e|`` over the position axes (K,) [m]; None without position axes."""
        columns = self.position_columns
        return np.linalg.norm(self.e[:, columns], axis=1) if columns.size else None

    @property
    def orientation_error_norm(self) -> np.ndarray | None:
        """``|e|`` over the orientation axes (K,) [rad]; None without orientation axes."""
        columns = self.orientation_columns
        return np.linalg.norm(self.e[:, columns], axis=1) if columns.size else None

    @property
    def error_norm(self) -> np.ndarray:
        """``|e|`` (K,) over every axis: [m] on position tasks; on tasks with orientation axes
        it adds metres and radians, so read :attr:`position_error_norm` [m] and
        :attr:`orientation_error_norm` [rad] instead."""
        return np.linalg.norm(self.e, axis=1)

    def final_error_text(self) -> str:
        """``"|e| position 3.1e-04 m, orientation 2.5e-03 rad"`` at the last sample."""
        parts = []
        if self.position_error_norm is not None:
            parts.append(f"position {self.position_error_norm[-1]:.2e} m")
        if self.orientation_error_norm is not None:
            parts.append(f"orientation {self.orientation_error_norm[-1]:.2e} rad")
        return "final |e|: " + ", ".join(parts)

    @property
    def phi_final(self) -> np.ndarray:
        """Final estimate (p,) [m]."""
        return self.phi_hat[-1].copy()

    def summary(self) -> dict[str, Any]:
        """Machine-readable summary (``summary.json``): names, true, initial and final
        parameters [m], the final ``max |phi_hat - phi_true|`` [m], the final tracking error over
        the position axes [m] and over the orientation axes [rad] (null when the task has none),
        duration [s]."""
        position, orientation = self.position_error_norm, self.orientation_error_norm
        return {
            "param_names": self.param_names,
            "phi_true": self.phi_true.tolist(),
            "phi_initial": self.phi_initial.tolist(),
            "phi_final": self.phi_final.tolist(),
            "max_abs_phi_error_final": float(np.abs(self.phi_error[-1]).max()),
            "tracking_error_final_position_m": None if position is None else float(position[-1]),
            "tracking_error_final_orientation_rad": (
                None if orientation is None else float(orientation[-1])
            ),
            "duration": float(self.t[-1]),
        }

    def at(self, time: float) -> int:
        """Index of the first sample at or after ``time`` [s]."""
        return min(int(np.searchsorted(self.t, time - 1e-12)), len(self.t) - 1)

    def save(self, path: str | Path) -> Path:
        """Write ``run.npz`` (compressed)."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        arrays: dict[str, Any] = {}
        for f in fields(self):
            value = getattr(self, f.name)
            arrays[f.name] = (
                np.asarray(value, dtype=str)
                if f.name in ("param_names", "axes", "joints", "frame", "information")
                else value
            )
        np.savez_compressed(path, **arrays)  # type: ignore[arg-type]
        return path

    @classmethod
    def load(cls, path: str | Path) -> RunResult:
        """Read a ``run.npz`` written by :meth:`save` (or by another tool using the schema).

        Raises:
            InvalidArgument: The file is missing, truncated, not an ``.npz`` of arrays, or lacks
                keys of the schema.
        """
        try:
            return cls._load(path)
        except (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile, zlib.error) as error:
            if isinstance(error, InvalidArgument):
                raise
            raise InvalidArgument(
                "path", f"{path} is not a readable run.npz ({type(error).__name__}: {error})"
            ) from None

    @classmethod
    def _load(cls, path: str | Path) -> RunResult:
        with np.load(path, allow_pickle=False) as data:
            missing = [k for k in REQUIRED_KEYS if k not in data]
            if missing:
                raise InvalidArgument("path", f"{path} lacks run.npz keys {missing}")
            kwargs: dict[str, Any] = {}
            for f in fields(cls):
                if f.name not in data:
                    continue
                value = data[f.name]
                if f.name in ("param_names", "axes", "joints"):
                    kwargs[f.name] = [str(v) for v in value]
                elif f.name in ("frame", "information"):
                    kwargs[f.name] = str(value)
                else:
                    kwargs[f.name] = value
            if "sigma_min" not in kwargs:
                kwargs["sigma_min"] = np.full(len(kwargs["t"]), np.nan)
        return cls(**kwargs)
