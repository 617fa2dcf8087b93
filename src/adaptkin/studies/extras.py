"""The ``study`` extra (Dask's distributed scheduler, pyarrow), imported only when needed.

Importing :mod:`adaptkin` or :mod:`adaptkin.studies` never imports dask or pyarrow: the functions
that need them call :func:`require_pyarrow` or :func:`require_distributed` in their body, which
raise :class:`~adaptkin.exceptions.MissingExtra` with the pip command
(``pip install 'adaptkin[study]'``) when they are absent.
"""

from __future__ import annotations

from typing import Any

from adaptkin.exceptions import MissingExtra

__all__ = ["require_distributed", "require_pyarrow"]


def require_pyarrow() -> tuple[Any, Any]:
    """Import and return ``(pyarrow, pyarrow.parquet)``.

    Raises:
        MissingExtra: pyarrow is not installed (the ``study`` extra).
    """
    try:
        import pyarrow
        import pyarrow.parquet
    except ImportError as error:
        raise MissingExtra("Study tables (Parquet)", "study", "pyarrow") from error
    return pyarrow, pyarrow.parquet


def require_distributed() -> Any:
    """Import and return ``dask.distributed``.

    Raises:
        MissingExtra: dask[distributed] is not installed (the ``study`` extra).
    """
    try:
        import dask.distributed
    except ImportError as error:
        raise MissingExtra("Running studies", "study", "dask.distributed") from error
    return dask.distributed
