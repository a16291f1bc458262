"""The plug-in manager: loads plug-ins, drives their lifecycles, tracks activation and faults.

Policy lives here, not in plug-ins: every hook runs under a guard, a hook that raises
sends its plug-in to DESTROYED with an alert, and a plug-in the arbitrator catches
misbehaving while planning is *faulted* (unavailable) until the operator re-activates
it.  Required plug-ins cannot be deactivated.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass

from carma.guidance.errors import PluginError, PluginLoadError
from carma.guidance.plugins.api import Plugin, StrategicPlugin, TacticalPlugin
from carma.guidance.plugins.lifecycle import RUNNING_STATES, PluginEvent, PluginLifecycle, PluginState
from carma.guidance.plugins.registry import discover_plugins, load_plugin_class
from carma.guidance.plugins.services import AlertLevel, PluginServices

_log = logging.getLogger(__name__)

#: Called with (plugin name) to build that plug-in's service locator.
ServicesFactory = Callable[[str], PluginServices]
#: Called with (level, text) to raise a system alert.
AlertSink = Callable[[AlertLevel, str], None]


@dataclass(frozen=True)
class PluginInfo:
    """A snapshot of one plug-in for the UI (``carma_msgs/PluginInfo``)."""

    name: str
    version: str
    description: str
    state: PluginState
    activated: bool
    available: bool
    required: bool
    strategic: bool
    tactical: bool
    fault: str


class PluginHandle:
    """One plug-in instance with its lifecycle, activation and fault bookkeeping."""

    def __init__(self, plugin: Plugin, required: bool, activated: bool) -> None:
        self.plugin = plugin
        self.name = plugin.plugin_name()
        self.lifecycle = PluginLifecycle(self.name)
        self.required = required
        self.activated = activated or required
        self.fault = ""
        self.next_loop_s: float | None = None

    @property
    def state(self) -> PluginState:
        """Lifecycle state."""
        return self.lifecycle.state

    @property
    def usable(self) -> bool:
        """Active, running, available by its own judgement and not faulted."""
        return self.activated and self.state in RUNNING_STATES and self.plugin.available and not self.fault

    def info(self) -> PluginInfo:
        """Snapshot for the UI."""
        return PluginInfo(
            name=self.name,
            version=type(self.plugin).version,
            description=type(self.plugin).description,
            state=self.state,
            activated=self.activated,
            available=self.plugin.available and not self.fault,
            required=self.required,
            strategic=isinstance(self.plugin, StrategicPlugin),
            tactical=isinstance(self.plugin, TacticalPlugin),
            fault=self.fault,
        )


class PluginManager:
    """Owns the plug-ins of one vehicle's guidance.

    Args:
        services_factory: builds the service locator for a plug-in name.
        alert: raises a system alert (level, text).
        required: names that must load; a missing required plug-in raises PluginLoadError.
        default_active: whether non-required plug-ins start activated.
    """

    def __init__(
        self,
        services_factory: ServicesFactory,
        alert: AlertSink | None = None,
        required: Sequence[str] = (),
        default_active: bool = True,
    ) -> None:
        self._services_factory = services_factory
        self._alert = alert or (lambda level, text: _log.warning("%s", text))
        self.required = tuple(required)
        self.default_active = default_active
        self._handles: dict[str, PluginHandle] = {}

    # -- loading ---------------------------------------------------------------
    def load(self, names: Iterable[str] | None = None, table: Mapping[str, str] | None = None) -> list[str]:
        """Load plug-ins by name (default: every discovered one); return the names loaded.

        A plug-in that fails to import or construct is skipped with an alert, unless it
        is required, which raises :class:`PluginLoadError`.
        """
        known = dict(discover_plugins() if table is None else table)
        wanted = list(known) if names is None else list(names)
        for name in self.required:
            if name not in wanted:
                wanted.append(name)
        loaded: list[str] = []
        for name in wanted:
            try:
                cls = load_plugin_class(name, known)
                self.add(cls)
            except PluginError as exc:
                if name in self.required:
                    raise PluginLoadError(f"required guidance plug-in {name!r} did not load: {exc}") from exc
                self._alert(AlertLevel.WARNING, f"guidance plug-in {name!r} skipped: {exc}")
                continue
            loaded.append(name)
        return loaded

    def add(self, plugin: type[Plugin] | Plugin) -> PluginHandle:
        """Add a plug-in class (constructed with its services) or a ready instance."""
        if isinstance(plugin, type):
            if not issubclass(plugin, Plugin):
                raise PluginLoadError(f"{plugin!r} is not a Plugin subclass")
            name = plugin.plugin_name()
            if name in self._handles:
                raise PluginLoadError(f"guidance plug-in {name!r} is already loaded")
            try:
                instance = plugin(self._services_factory(name))
            except Exception as exc:
                raise PluginLoadError(f"guidance plug-in {name!r} failed to construct: {exc}") from exc
        elif isinstance(plugin, Plugin):
            instance = plugin
            name = instance.plugin_name()
            if name in self._handles:
                raise PluginLoadError(f"guidance plug-in {name!r} is already loaded")
        else:
            raise PluginLoadError(f"{plugin!r} is neither a Plugin subclass nor a Plugin")
        handle = PluginHandle(instance, required=name in self.required, activated=self.default_active)
        self._handles[name] = handle
        return handle

    # -- lookup ----------------------------------------------------------------
    def names(self) -> list[str]:
        """Loaded plug-in names in load order."""
        return list(self._handles)

    def handle(self, name: str) -> PluginHandle:
        """The handle of ``name``; raises PluginError when unknown."""
        try:
            return self._handles[name]
        except KeyError:
            raise PluginError(f"no guidance plug-in named {name!r} (loaded: {', '.join(self._handles)})") from None

    def handles(self) -> list[PluginHandle]:
        """All handles in load order."""
        return list(self._handles.values())

    def infos(self) -> list[PluginInfo]:
        """UI snapshots of every plug-in."""
        return [h.info() for h in self._handles.values()]

    def usable_strategic(self, priority: Sequence[str]) -> list[PluginHandle]:
        """Usable strategic plug-ins: those in ``priority`` first, in that order, then the rest by name."""
        rank = {name: i for i, name in enumerate(priority)}
        usable = [h for h in self._handles.values() if h.usable and isinstance(h.plugin, StrategicPlugin)]
        return sorted(usable, key=lambda h: (rank.get(h.name, len(rank)), h.name))

    def tactical(self, name: str) -> TacticalPlugin | None:
        """The tactical plug-in ``name`` if loaded and usable."""
        handle = self._handles.get(name)
        if handle is None or not handle.usable or not isinstance(handle.plugin, TacticalPlugin):
            return None
        return handle.plugin

    # -- lifecycle -------------------------------------------------------------
    def _run_hook(self, handle: PluginHandle, event: PluginEvent, hook: str) -> bool:
        handle.lifecycle.handle(event)
        try:
            getattr(handle.plugin, hook)()
        except Exception as exc:  # plug-in code is untrusted: any error destroys it
            handle.fault = f"{hook} raised {type(exc).__name__}: {exc}"
            self._alert(AlertLevel.WARNING, f"guidance plug-in {handle.name!r} failed: {handle.fault}")
            if handle.state is not PluginState.DESTROYING:
                handle.lifecycle.handle(PluginEvent.HOOK_FAILED)
            if handle.state is PluginState.DESTROYING:
                self._terminate_hook(handle)
            return False
        if handle.state in (PluginState.INITIALIZING, PluginState.RESUMING, PluginState.SUSPENDING):
            handle.lifecycle.handle(PluginEvent.HOOK_DONE)
        return True

    def _terminate_hook(self, handle: PluginHandle) -> None:
        try:
            handle.plugin.terminate()
        except Exception as exc:
            handle.lifecycle.handle(PluginEvent.HOOK_FAILED)
            self._alert(AlertLevel.WARNING, f"guidance plug-in {handle.name!r}: terminate raised {exc}")
        else:
            handle.lifecycle.handle(PluginEvent.HOOK_DONE)

    def initialize_all(self) -> None:
        """Initialize every uninitialized plug-in, then resume the activated ones."""
        for handle in self._handles.values():
            if handle.state is PluginState.UNINITIALIZED:
                self._run_hook(handle, PluginEvent.INITIALIZE, "initialize")
        for handle in self._handles.values():
            if handle.activated and handle.state is PluginState.INITIALIZED:
                self._run_hook(handle, PluginEvent.RESUME, "resume")

    def set_activation(self, name: str, active: bool) -> str:
        """Operator activation; returns "" on success or the reason it was refused.

        Activating clears a planning fault; a destroyed plug-in cannot be activated.
        """
        handle = self.handle(name)
        if not active and handle.required:
            return f"plug-in {name!r} is required and cannot be deactivated"
        if active and handle.state is PluginState.DESTROYED:
            return f"plug-in {name!r} was destroyed ({handle.fault or 'terminated'}); restart guidance to reload it"
        handle.activated = active
        if active:
            handle.fault = ""
            if handle.lifecycle.can(PluginEvent.RESUME):
                self._run_hook(handle, PluginEvent.RESUME, "resume")
        elif handle.lifecycle.can(PluginEvent.SUSPEND):
            self._run_hook(handle, PluginEvent.SUSPEND, "suspend")
        return ""

    def tick(self, now: float) -> None:
        """Run the ``loop`` hook of every running plug-in whose period has elapsed."""
        for handle in self._handles.values():
            if not handle.activated or handle.state not in RUNNING_STATES:
                continue
            if handle.next_loop_s is not None and now < handle.next_loop_s:
                continue
            period = max(float(type(handle.plugin).loop_period_s), 1e-3)
            handle.next_loop_s = now + period if handle.next_loop_s is None else max(handle.next_loop_s + period, now)
            self._run_hook(handle, PluginEvent.LOOP, "loop")

    def terminate_all(self) -> None:
        """Terminate every live plug-in (idempotent)."""
        for handle in self._handles.values():
            if handle.state is PluginState.DESTROYED:
                continue
            if handle.state is PluginState.UNINITIALIZED:
                handle.lifecycle.handle(PluginEvent.TERMINATE)
                continue
            if handle.lifecycle.can(PluginEvent.TERMINATE):
                handle.lifecycle.handle(PluginEvent.TERMINATE)
                self._terminate_hook(handle)

    # -- faults ----------------------------------------------------------------
    def mark_faulted(self, name: str, reason: str) -> None:
        """Mark ``name`` unavailable after it misbehaved while planning, with an alert."""
        handle = self.handle(name)
        handle.fault = reason
        self._alert(AlertLevel.WARNING, f"guidance plug-in {name!r} marked unavailable: {reason}")


__all__ = ["PluginInfo", "PluginHandle", "PluginManager", "ServicesFactory", "AlertSink"]
