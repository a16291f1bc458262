"""A context: one clock, one executor, one transport and the graph registry they share.

Every node belongs to a context.  A simulation uses :meth:`Context.simulated` (a
:class:`SimClock` advanced by a deterministic :class:`SimExecutor`); live runs use
:meth:`Context.realtime`.  The transport (``inproc`` or ``zenoh``) is chosen by
configuration and invisible to node code.
"""

from __future__ import annotations

import logging
import zlib
from pathlib import Path
from typing import Any, Callable, TypeVar

import numpy as np

from carma.core.clock import SimClock, WallClock
from carma.core.executor import Executor, RealtimeExecutor, SimExecutor
from carma.core.graph import Graph
from carma.core.transport import Transport, create_transport

__all__ = ["Context"]

N = TypeVar("N")

ROSOUT = "/rosout"


class _SimTimeFormatter(logging.Formatter):
    def format(self, record: logging.LogRecord) -> str:
        t = getattr(record, "carma_time", None)
        node = getattr(record, "carma_node", record.name)
        stamp = f"{t:12.3f}" if t is not None else " " * 12
        return f"{stamp} {record.levelname:<5} {node}: {record.getMessage()}"


class Context:
    def __init__(self, *, clock: Any = None, executor: Executor | None = None,
                 transport: str | Transport = "inproc", seed: int = 0,
                 log_file: str | Path | None = None, rosout: bool = True,
                 transport_options: dict[str, Any] | None = None) -> None:
        if executor is None:
            executor = SimExecutor(clock) if isinstance(clock, SimClock) else RealtimeExecutor(clock)
        self.executor = executor
        self.clock = executor.clock
        self.seed = int(seed)
        self.graph = Graph()
        self.nodes: dict[str, Any] = {}
        self.failures: list[tuple[str, str, str]] = []
        self.callback_errors: list[str] = []
        executor.error_handler = self._callback_error
        self.transport: Transport = (create_transport(transport, **(transport_options or {}))
                                     if isinstance(transport, str) else transport)
        self.transport.attach(self)
        self._rosout: tuple[Callable[[Any], None], type] | None = None
        self._rosout_enabled = rosout
        self._log_handler: logging.Handler | None = None
        if log_file is not None:
            self.set_log_file(log_file)
        self._closed = False

    # ------------------------------------------------------------------ factories
    @classmethod
    def simulated(cls, seed: int = 0, start_s: float = 0.0, **kwargs: Any) -> "Context":
        return cls(executor=SimExecutor(SimClock(start_s)), seed=seed, **kwargs)

    @classmethod
    def realtime(cls, seed: int = 0, **kwargs: Any) -> "Context":
        return cls(executor=RealtimeExecutor(WallClock()), seed=seed, **kwargs)

    @property
    def simulated_time(self) -> bool:
        return isinstance(self.executor, SimExecutor)

    # ------------------------------------------------------------------ nodes
    def add_node(self, node_cls: Callable[..., N], name: str, namespace: str = "/",
                 params: Any = None, *, activate: bool = True, **kwargs: Any) -> N:
        """Create a node, configure it and (by default) activate it."""
        node = node_cls(self, name, namespace, params, **kwargs)
        self.nodes[node.fqn] = node
        if node.configure() and activate:
            node.activate()
        return node

    def _forget(self, node: Any) -> None:
        self.nodes.pop(node.fqn, None)

    def report_failure(self, node: Any, what: str, exc: BaseException) -> None:
        self.failures.append((node.fqn, what, f"{type(exc).__name__}: {exc}"))

    def _callback_error(self, exc: BaseException, callback: Callable[..., Any]) -> None:
        owner = getattr(callback, "__self__", None)
        where = getattr(owner, "fqn", None) or getattr(callback, "__qualname__", repr(callback))
        text = f"{where}: callback raised {type(exc).__name__}: {exc}"
        self.callback_errors.append(text)
        logging.getLogger("carma.context").error(text, exc_info=exc)

    # ------------------------------------------------------------------ randomness
    def rng_for(self, key: str) -> np.random.Generator:
        """A generator that depends only on the context seed and ``key`` (a node or model name),
        so adding a vehicle does not change another's noise."""
        return np.random.default_rng([self.seed, zlib.crc32(key.encode("utf-8"))])

    # ------------------------------------------------------------------ logging
    def rosout_publisher(self) -> tuple[Callable[[Any], None], type] | None:
        if not self._rosout_enabled:
            return None
        if self._rosout is None:
            from carma.msgs import carma_msgs
            log_type = carma_msgs.Log
            self._rosout = (self.transport.advertise(ROSOUT, log_type), log_type)
        return self._rosout

    def set_log_file(self, path: str | Path, level: int = logging.INFO) -> None:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        handler = logging.FileHandler(path, mode="w", encoding="utf-8")
        handler.setFormatter(_SimTimeFormatter())
        handler.setLevel(level)
        root = logging.getLogger("carma")
        root.addHandler(handler)
        if root.level == logging.NOTSET or root.level > level:
            root.setLevel(level)
        self._log_handler = handler

    # ------------------------------------------------------------------ spinning
    def now(self) -> float:
        return self.clock.now()

    def spin_for(self, duration_s: float) -> None:
        self.executor.spin_for(duration_s)

    def spin_until(self, t_s: float) -> None:
        self.executor.spin_until(t_s)

    def spin_until_done(self, predicate: Callable[[], bool], timeout_s: float) -> bool:
        return self.executor.spin_until_done(predicate, timeout_s)

    def spin(self) -> None:
        """Real time only: run until :meth:`stop` (or Ctrl-C)."""
        if isinstance(self.executor, RealtimeExecutor):
            self.executor.spin()
        else:
            raise RuntimeError("spin() runs forever; use spin_for() with simulated time")

    def stop(self) -> None:
        self.executor.stop()

    # ------------------------------------------------------------------ teardown
    def shutdown(self) -> None:
        """Shut every node down (idempotent), then the transport."""
        if self._closed:
            return
        self._closed = True
        for node in list(self.nodes.values())[::-1]:
            node.shutdown()
        self.transport.close()
        if self._log_handler is not None:
            logging.getLogger("carma").removeHandler(self._log_handler)
            self._log_handler.close()
            self._log_handler = None

    def __enter__(self) -> "Context":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.shutdown()
