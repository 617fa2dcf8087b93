"""The record of a run, and its stable ``run.npz`` schema.

Schema (K samples, m task axes, n active joints, nq configuration size, p parameters):

========================  ============  ======================================================
key                       shape         meaning [unit]
========================  ============  ======================================================
``t``                     (K,)          time [s]
``x``                     (K, m)        measured task-frame position [m]
``x_desired``             (K, m)        desired position [m]
``e``                     (K, m)        tracking error ``x_desired - x`` [m]
``tau``                   (K, n)        joint-velocity command [rad/s]
``q``                     (K, nq)       joint configuration [rad, m]
``phi_hat``               (K, p)        parameter estimate [m]
``phi_true``              (p,)          true parameters [m] (NaN where unknown)
``phi_initial``           (p,)          initial estimate [m]
``param_names``           (p,)          parameter names ``<joint>.<axis>``
``lambda_min``            (K,)          ``lambda_min(sum_i W_i^T W_i)`` of the history stack
``sigma_min``             (K,)          smallest singular value of ``Jhat`` [m/rad]
``axes``, ``joints``      (m,), (n,)    task axes and active joint names
``frame``                 ()            task frame name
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

    @property
    def phi_error(self) -> np.ndarray:
        """``phi_hat - phi_true`` (K, p) [m]."""
        return self.phi_hat - self.phi_true[None, :]

    @property
    def error_norm(self) -> np.ndarray:
        """``|e|`` (K,) [m]."""
        return np.linalg.norm(self.e, axis=1)

    @property
    def phi_final(self) -> np.ndarray:
        """Final estimate (p,) [m]."""
        return self.phi_hat[-1].copy()

    def summary(self) -> dict[str, Any]:
        """Machine-readable summary (``summary.json``): names, true, initial and final
        parameters [m], the final ``max |phi_hat - phi_true|`` [m] and ``|e|`` [m], duration [s]."""
        return {
            "param_names": self.param_names,
            "phi_true": self.phi_true.tolist(),
            "phi_initial": self.phi_initial.tolist(),
            "phi_final": self.phi_final.tolist(),
            "max_abs_phi_error_final": float(np.abs(self.phi_error[-1]).max()),
            "tracking_error_final": float(self.error_norm[-1]),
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
                if f.name in ("param_names", "axes", "joints", "frame")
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
                elif f.name == "frame":
                    kwargs[f.name] = str(value)
                else:
                    kwargs[f.name] = value
            if "sigma_min" not in kwargs:
                kwargs["sigma_min"] = np.full(len(kwargs["t"]), np.nan)
        return cls(**kwargs)
