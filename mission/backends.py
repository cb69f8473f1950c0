"""Finds a backend by the name a robot file gives it, without the mission importing any backend.

Built-in backends are listed here by module path; a package can add its own through the ``triage.backends``
entry point group (``name = "package.module"``). A backend module is only imported when a file names it, so
``mission`` stays free of the simulator and of every driver's dependencies.
"""

from __future__ import annotations

import importlib
from importlib.metadata import entry_points
from types import ModuleType

BUILTIN = {
    "sim": "backends.sim",
    "nmea": "backends.drivers.nmea",
    "ouster": "backends.drivers.ouster",
    "spot": "backends.drivers.spot",
    "simplebgc": "backends.drivers.simplebgc",
    "arkit": "backends.drivers.arkit",
    "loopback": "backends.loopback",
}
GROUP = "triage.backends"


class BackendError(RuntimeError):
    """A backend cannot start its devices (a fake's port in use, say); the message says which and why."""


def known_backends() -> dict[str, str]:
    """Backend name -> module path: the built-in ones and those installed packages declare."""
    found = dict(BUILTIN)
    for ep in entry_points(group=GROUP):
        found.setdefault(ep.name, ep.value)
    return found


def load_backend(name: str) -> ModuleType:
    """The backend module called ``name``; KeyError naming the known ones if there is none."""
    backends = known_backends()
    if name not in backends:
        raise KeyError(f"unknown backend {name!r} (known: {', '.join(sorted(backends))})")
    return importlib.import_module(backends[name])
