"""The route store: the routes of one directory, loaded once per process and shared.

Every node of every vehicle in a process that needs the routes of a directory asks
:meth:`RouteStore.shared` and gets the same store, whose routes are frozen
(:meth:`Route.freeze`: immutable geometry, no overrides), so sharing them between
vehicles is safe.  Each route file is parsed at most once per process
(:func:`~carma.environment.route.files.load_shared_route_file`).

The store holds no per-vehicle state.  Infrastructure overrides belong to the route
node of each vehicle (:class:`~carma.environment.route.active.OverrideBook`), which
publishes the route in force with its overrides as ``active_route``
(:mod:`carma.environment.route.active`).
"""

from __future__ import annotations

import threading
from pathlib import Path
from types import MappingProxyType
from typing import Mapping

from carma.environment.route.errors import RouteFileError, RouteNotFound
from carma.environment.route.files import route_files, scan_route_directory
from carma.environment.route.route import Route

__all__ = ["RouteStore", "DEFAULT_ROUTE_DIRECTORY", "route_directory_path"]

DEFAULT_ROUTE_DIRECTORY = Path(__file__).resolve().parents[2] / "data" / "routes"
"""The shipped routes (``carma/data/routes``): the store of an empty ``route_directory``."""


def route_directory_path(directory: str | Path | None) -> Path:
    """The directory a ``route_directory`` parameter names (empty or None: the shipped routes)."""
    if directory is None or str(directory) == "":
        return DEFAULT_ROUTE_DIRECTORY
    return Path(directory)


def _signature(files: list[Path]) -> tuple[tuple[str, int, int], ...]:
    """What tells a directory's contents changed without reading it: name, size, mtime."""
    out = []
    for path in files:
        try:
            st = path.stat()
        except OSError:
            out.append((path.name, -1, -1))
            continue
        out.append((path.name, st.st_size, st.st_mtime_ns))
    return tuple(out)


class RouteStore:
    """The valid routes of one directory (by name) and the problems of the rejected files.

    Build it with :meth:`shared` (the process-wide instance) or :meth:`load` (a new
    one).  Routes are frozen and shared; a rejected file is one line in :attr:`errors`
    and does not stop the others; a missing directory raises :class:`RouteError`.
    """

    _shared: dict[str, "RouteStore"] = {}
    _lock = threading.Lock()

    def __init__(self, directory: Path, routes: Mapping[str, Route], errors: list[RouteFileError],
                 signature: tuple[tuple[str, int, int], ...] = ()) -> None:
        self.directory = directory
        self.routes: Mapping[str, Route] = MappingProxyType(dict(routes))
        self.errors: tuple[RouteFileError, ...] = tuple(errors)
        self._signature = signature

    def __repr__(self) -> str:
        return f"RouteStore({str(self.directory)!r}, {len(self.routes)} routes, {len(self.errors)} rejected)"

    # -- construction ----------------------------------------------------------------
    @classmethod
    def load(cls, directory: str | Path | None) -> "RouteStore":
        """A new store of ``directory`` (empty or None: the shipped routes); route files
        already parsed in this process are not parsed again."""
        path = route_directory_path(directory).resolve()
        files = route_files(path)
        signature = _signature(files)
        routes, errors = scan_route_directory(path)
        return cls(path, routes, errors, signature)

    @classmethod
    def shared(cls, directory: str | Path | None) -> "RouteStore":
        """The process-wide store of ``directory``, keyed by its resolved path.

        Loaded on first use; later calls return the same instance while the directory's
        files (names, sizes, modification times) are unchanged, else a reloaded one."""
        path = route_directory_path(directory).resolve()
        key = str(path)
        with cls._lock:
            store = cls._shared.get(key)
        if store is not None and store._signature == _signature(route_files(path)):
            return store
        store = cls.load(path)
        with cls._lock:
            cls._shared[key] = store
        return store

    @classmethod
    def existing(cls, directory: str | Path | None) -> "RouteStore | None":
        """The shared store of ``directory`` if this process has loaded it, else None
        (never touches the disk: what a consumer of ``active_route`` asks)."""
        path = route_directory_path(directory)
        try:
            key = str(path.resolve())
        except OSError:
            return None
        with cls._lock:
            return cls._shared.get(key)

    @classmethod
    def clear_shared(cls) -> None:
        """Forget every shared store (tests)."""
        with cls._lock:
            cls._shared.clear()

    # -- look-ups --------------------------------------------------------------------
    def __contains__(self, name: object) -> bool:
        return name in self.routes

    def __len__(self) -> int:
        return len(self.routes)

    def names(self) -> list[str]:
        """Route names, sorted."""
        return sorted(self.routes)

    def get(self, name: str) -> Route | None:
        """The shared route ``name``, None if the store has none."""
        return self.routes.get(name)

    def route(self, name: str) -> Route:
        """The shared route ``name``; :class:`RouteNotFound` naming the store and its routes."""
        route = self.routes.get(name)
        if route is None:
            known = ", ".join(self.names()) or "none"
            raise RouteNotFound(f"no route named {name!r} in {self.directory} (available: {known})")
        return route

