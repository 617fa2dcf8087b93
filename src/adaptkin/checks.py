"""Argument checks shared by the library's constructors, raising :class:`InvalidArgument`."""

from __future__ import annotations

import numpy as np

from adaptkin.exceptions import InvalidArgument

__all__ = ["as_vector"]


def as_vector(value: object, size: int, name: str, positive: bool = True) -> np.ndarray:
    """``value`` as a float vector (size,): a scalar is repeated.

    Args:
        value: Scalar or array-like of ``size`` values.
        size: Expected length.
        name: The argument's name, for the error.
        positive: Require finite values > 0; otherwise any value but NaN (infinite bounds).

    Raises:
        InvalidArgument: Wrong shape, NaN, or (``positive``) a value that is not finite and > 0.
    """
    array = np.asarray(value, dtype=float)
    if array.ndim == 0:
        array = np.full(size, float(array))
    if array.shape != (size,):
        raise InvalidArgument(name, f"expected a scalar or {size} values, got shape {array.shape}")
    if np.any(np.isnan(array)) or (positive and not np.all(np.isfinite(array) & (array > 0))):
        raise InvalidArgument(name, f"must be finite{' and > 0' if positive else ''}: {array}")
    return array
