"""Meshcat, the optional ``viewer`` extra, imported only when a view is asked for.

Every function of :mod:`adaptkin.views` that needs meshcat calls :func:`require_meshcat` inside
its body, so that importing :mod:`adaptkin` or :mod:`adaptkin.views` never imports meshcat; without
it those functions raise :class:`~adaptkin.exceptions.MissingExtra` naming the extra
(``pip install 'adaptkin[viewer]'``).
"""

from __future__ import annotations

from typing import Any

from adaptkin.exceptions import MissingExtra

__all__ = ["require_meshcat"]


def require_meshcat() -> Any:
    """Import and return the ``meshcat`` module (with ``meshcat.geometry`` loaded).

    Returns:
        The ``meshcat`` module.

    Raises:
        MissingExtra: meshcat is not installed (the ``viewer`` extra).
    """
    try:
        import meshcat
        import meshcat.geometry  # noqa: F401
    except ImportError as error:
        raise MissingExtra("The Meshcat viewer", "viewer", "meshcat") from error
    return meshcat
