"""
The registry of the hardware bridge's backends: a name to a :class:`~.interface.Backend` class.

A backend is an installed package that declares its class under the Python entry-point group
``scara_hardware.backends`` (as pluginlib finds ros2_control's hardware plugins): e.g.
scara_board_link's setup.py declares ``link = scara_board_link.backend:BoardLinkBackend``.  This
package names none, so a new bus is a new package, with no change here.
"""

from __future__ import annotations

from importlib.metadata import entry_points

from .interface import Backend

__all__ = ['GROUP', 'available', 'load', 'UnknownBackend']

GROUP = 'scara_hardware.backends'


class UnknownBackend(ValueError):
    """No installed package provides the backend asked for (or its class cannot be loaded)."""


def available() -> list[str]:
    """Return the names of the installed backends, sorted."""
    return sorted({ep.name for ep in entry_points(group=GROUP)})


def load(name: str) -> type[Backend]:
    """Return the backend class installed as ``name``; UnknownBackend saying what is installed."""
    found = [ep for ep in entry_points(group=GROUP) if ep.name == name]
    if not found:
        raise UnknownBackend(
            f"backend '{name}' is not installed (installed: {', '.join(available()) or 'none'}; "
            f"a backend is a package declaring an entry point in the group '{GROUP}')"
        )
    try:
        cls = found[0].load()
    except Exception as exc:  # noqa: BLE001 - an installed backend that cannot be imported
        raise UnknownBackend(
            f"backend '{name}' ({found[0].value}) cannot be loaded: {type(exc).__name__}: {exc}"
        ) from exc
    if not (isinstance(cls, type) and issubclass(cls, Backend)):
        raise UnknownBackend(f"backend '{name}' ({found[0].value}) is not a Backend class")
    return cls
