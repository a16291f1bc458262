"""The plug-in manager: loads plug-ins, drives their lifecycles, tracks activation and faults.

Policy lives here, not in plug-ins: every hook runs under a guard, a hook that raises
sends its plug-in to DESTROYED with an alert, and a plug-in the arbitrator catches
misbehaving while planning is *faulted* (unavailable) until the operator re-activates
it.  Required plug-ins cannot be deactivated.

Deadlines.  Every call into plug-in code -- ``plan_trajectory`` (from the arbitrator),
``plan_subtrajectory`` (through :meth:`PluginManager.tactical`), ``loop`` and the lifecycle
hooks -- runs on the plug-in's worker thread (:mod:`carma.guidance.plugins.deadline`)
with a wall-time budget: ``planning_budget_s`` (the arbitrator sets it from its
``plugin_budget_s``; a plug-in's own ``planning_budget_s`` overrides it), ``loop_budget_s``
and ``lifecycle_budget_s``.  A call that answers in time is exactly a direct call.  A
call that overruns leaves the caller at its budget and the plug-in *late*:

* unavailable, with its reason (``"planning call exceeded 0.10 s budget (took 2.00 s)"``;
  "still running" until it returns) in :meth:`PluginManager.unavailable_plugins`, the
  UI snapshot and a WARNING alert; the late call's result is thrown away;
* not called again while that call runs (no concurrent calls into one plug-in);
* back once the late call has returned and a cooldown has passed (``retry_cooldown_s``,
  doubled for each further overrun in a row up to ``max_retry_cooldown_s``, reset by a
  call that answers in time).  Its next call is the test: in time, it stays back.

A late lifecycle hook keeps the plug-in in its transitional state (INITIALIZING,
RESUMING, SUSPENDING) until the hook returns; its outcome is then applied as usual.
A late call keeps running beside the executor (Python cannot stop it): the manager does
not call that plug-in again until it returned, but whatever the call does meanwhile
through its services (publishing, alerts, logs) happens from its worker thread.

On a simulated clock guidance builds the manager with ``threaded_calls=False``: each call
runs on the caller's thread and is judged against its budget when it returns (the same
outcome for a call in time, without two thread wake-ups per call; an overrun is late as
above, already returned, so its cooldown starts at the next :meth:`PluginManager.tick`).
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from carma.guidance.errors import GuidanceConfigError, PluginError, PluginLoadError
from carma.guidance.plugins.api import Plugin, StrategicPlugin, TacticalPlugin
from carma.guidance.plugins.deadline import LATE, OK, RAISED, CallRecord, CallResult, PluginWorker
from carma.guidance.plugins.lifecycle import RUNNING_STATES, PluginEvent, PluginLifecycle, PluginState
from carma.guidance.plugins.params import PluginConfigError, validate_plugin_params
from carma.guidance.plugins.registry import KIND, PluginRegistry, discover_plugins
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


class LateCall:
    """A plug-in call that overran its budget: still running, or returned and cooling down."""

    __slots__ = ("record", "hook", "pending_event", "retry_at_s")

    def __init__(self, record: CallRecord, hook: str, pending_event: bool) -> None:
        self.record = record
        self.hook = hook
        #: A lifecycle hook whose HOOK_DONE / HOOK_FAILED is applied when it returns.
        self.pending_event = pending_event
        #: Clock time from which the plug-in may be called again (set once it returned).
        self.retry_at_s: float | None = None

    @property
    def returned(self) -> bool:
        return self.record.done.is_set()

    @property
    def reason(self) -> str:
        r = self.record
        took = r.elapsed_s
        tail = f"took {took:.2f} s" if took is not None else "still running"
        return f"{r.label} exceeded {r.budget_s:.2f} s budget ({tail})"


class PluginHandle:
    """One plug-in instance with its lifecycle, activation and fault bookkeeping."""

    def __init__(self, plugin: Plugin, required: bool, activated: bool, *, threaded: bool = True) -> None:
        self.plugin = plugin
        self.name = plugin.plugin_name()
        self.lifecycle = PluginLifecycle(self.name)
        self.required = required
        self.activated = activated or required
        self.fault = ""
        self.next_loop_s: float | None = None
        #: The call that overran its budget, until the plug-in is back (see the module doc).
        self.late: LateCall | None = None
        #: Overruns in a row (reset when the kind of call that overran answers in time);
        #: sets the cooldown.
        self.overruns = 0
        self.late_label = ""
        self.worker = PluginWorker(self.name, threaded=threaded)

    @property
    def state(self) -> PluginState:
        """Lifecycle state."""
        return self.lifecycle.state

    @property
    def usable(self) -> bool:
        """Active, running, available by its own judgement, not faulted and not late."""
        return (self.activated and self.state in RUNNING_STATES and self.plugin.available and not self.fault
                and self.late is None)

    @property
    def unavailable_reason(self) -> str:
        """Why the plug-in is not usable ("" when it is)."""
        if self.fault:
            return self.fault
        if self.late is not None:
            return self.late.reason
        if not self.activated:
            return "deactivated"
        if self.state not in RUNNING_STATES:
            return f"not running ({self.state.value})"
        if not self.plugin.available:
            return self.plugin.unavailable_reason or "reports itself unavailable"
        return ""

    def info(self) -> PluginInfo:
        """Snapshot for the UI."""
        return PluginInfo(
            name=self.name,
            version=type(self.plugin).version,
            description=type(self.plugin).description,
            state=self.state,
            activated=self.activated,
            available=self.plugin.available and not self.fault and self.late is None,
            required=self.required,
            strategic=isinstance(self.plugin, StrategicPlugin),
            tactical=isinstance(self.plugin, TacticalPlugin),
            fault=self.fault or (self.late.reason if self.late is not None else ""),
        )


class TacticalProxy:
    """What :meth:`PluginManager.tactical` hands out: the tactical plug-in, with
    ``plan_subtrajectory`` run under the planning budget.  A late (or busy) call counts as
    "did not plan" (False).  Other attributes are the plug-in's own."""

    def __init__(self, manager: "PluginManager", handle: PluginHandle) -> None:
        self._manager = manager
        self._handle = handle
        self.plugin = handle.plugin

    def plan_subtrajectory(self, trajectory: Any, start_dist_m: float, end_dist_m: float,
                           target_lane: int | None = None) -> bool:
        handle = self._handle
        result = self._manager.call(handle, "plan_subtrajectory", handle.plugin.plan_subtrajectory,  # type: ignore[attr-defined]
                                    (trajectory, start_dist_m, end_dist_m, target_lane),
                                    self._manager.planning_budget_for(handle))
        if result.outcome == RAISED:
            raise result.error  # type: ignore[misc]  # the caller handles another plug-in's error
        return bool(result.value) if result.outcome == OK else False

    def __getattr__(self, name: str) -> Any:
        return getattr(self.plugin, name)


class PluginManager:
    """Owns the plug-ins of one vehicle's guidance.

    Args:
        services_factory: builds the service locator for a plug-in name.
        alert: raises a system alert (level, text).
        required: names that must load; a missing required plug-in raises PluginLoadError.
        default_active: whether non-required plug-ins start activated.
        params_source: names where the plug-in parameters came from, for errors about keys
            ``params_origins`` does not know (default "parameters of guidance plug-in 'X'").
        params_origins: dotted key -> file or ``--set`` argument that set it (as
            :class:`~carma.core.params.ConfigLayers` keeps them), so an error names the layer.
        params_prefix: the dotted key under which the plug-in sections sit in that
            configuration (e.g. ``guidance.plugin_params``; a plug-in's is ``<prefix>.<name>``).

    Parameters.  Before a plug-in class is built, its section (``services.params`` from
    the factory) is validated into the class's ``Params`` dataclass
    (:func:`~carma.guidance.plugins.params.validate_plugin_params`) and handed over as
    ``services.params``; a bad section raises :class:`PluginConfigError` -- a
    configuration mistake stops loading even for an optional plug-in.
    """

    def __init__(
        self,
        services_factory: ServicesFactory,
        alert: AlertSink | None = None,
        required: Sequence[str] = (),
        default_active: bool = True,
        *,
        planning_budget_s: float = 0.1,
        loop_budget_s: float = 0.1,
        lifecycle_budget_s: float = 1.0,
        retry_cooldown_s: float = 2.0,
        max_retry_cooldown_s: float = 60.0,
        budget_scale: float = 1.0,
        threaded_calls: bool = True,
        params_source: str = "",
        params_origins: Mapping[str, str] | None = None,
        params_prefix: str = "",
    ) -> None:
        self._services_factory = services_factory
        self._params_source = params_source
        self._params_origins = dict(params_origins or {})
        self._params_prefix = params_prefix
        self._alert = alert or (lambda level, text: _log.warning("%s", text))
        self.required = tuple(required)
        self.default_active = default_active
        self._handles: dict[str, PluginHandle] = {}
        for key, value in (("planning_budget_s", planning_budget_s), ("loop_budget_s", loop_budget_s),
                           ("lifecycle_budget_s", lifecycle_budget_s), ("retry_cooldown_s", retry_cooldown_s),
                           ("max_retry_cooldown_s", max_retry_cooldown_s), ("budget_scale", budget_scale)):
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) \
                    or value <= 0:
                raise GuidanceConfigError(f"plug-in manager: {key} must be a finite number > 0, got {value!r}")
        #: Wall-time budget of a planning call [s] (the arbitrator sets it from its params).
        self.planning_budget_s = float(planning_budget_s)
        #: Wall-time budget of a ``loop`` call [s].
        self.loop_budget_s = float(loop_budget_s)
        #: Wall-time budget of ``initialize``, ``resume``, ``suspend`` and ``terminate`` [s].
        self.lifecycle_budget_s = float(lifecycle_budget_s)
        #: Time [s of the clock given to tick] a late plug-in waits, after its call returned.
        self.retry_cooldown_s = float(retry_cooldown_s)
        self.max_retry_cooldown_s = float(max(max_retry_cooldown_s, retry_cooldown_s))
        #: Multiplies every budget.  1 in real time; a simulated run may give more (e.g. 10)
        #: so that a loaded machine does not change its outcome -- a plug-in that hangs is
        #: still left behind, only later.
        self.budget_scale = float(budget_scale)
        #: True: every plug-in call runs on the plug-in's worker thread (real time).  False
        #: (simulated clocks): on the caller's thread, judged against its budget when it
        #: returns -- the same outcome for a call within budget without two thread wake-ups
        #: per call, but a call that never returns stops the run
        #: (:mod:`carma.guidance.plugins.deadline`).
        self.threaded_calls = bool(threaded_calls)

    # -- loading ---------------------------------------------------------------
    def load(self, names: Iterable[str] | None = None, table: Mapping[str, str] | None = None) -> list[str]:
        """Load plug-ins by name (default: every discovered one); return the names loaded.

        A plug-in that fails to import or construct is skipped with an alert (the system
        degrades), unless it is required, which raises :class:`PluginLoadError`.  A name in
        ``names`` that nothing registers is a configuration mistake (a typo must not quietly
        run without the plug-in): it raises :class:`PluginLoadError` too.
        """
        known = dict(discover_plugins() if table is None else table)
        wanted = list(known) if names is None else list(names)
        unknown = [name for name in wanted if name not in known]
        if unknown:
            plural = "s" if len(unknown) > 1 else ""
            raise PluginLoadError(f"unknown {KIND}{plural} {', '.join(map(repr, unknown))} "
                                  f"(known {KIND}s: {', '.join(sorted(known)) or 'none'})")
        for name in self.required:
            if name not in wanted:
                wanted.append(name)
        registry = PluginRegistry(known, entry_points=())
        loaded: list[str] = []
        for name in wanted:
            try:
                cls = registry.load(name)
                self.add(cls)
            except PluginConfigError:
                raise  # a configuration mistake: never run quietly without the plug-in
            except PluginError as exc:
                if name in self.required:
                    raise PluginLoadError(f"required {KIND} {name!r} did not load: {exc}") from exc
                self._alert(AlertLevel.WARNING, f"{KIND} {name!r} skipped: {exc}")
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
            services = self._services_factory(name)
            services.params = self.validate_params(plugin, name, services.params)
            try:
                instance = plugin(services)
            except PluginConfigError:
                raise
            except Exception as exc:
                raise PluginLoadError(f"guidance plug-in {name!r} failed to construct: {exc}") from exc
        elif isinstance(plugin, Plugin):
            instance = plugin
            name = instance.plugin_name()
            if name in self._handles:
                raise PluginLoadError(f"guidance plug-in {name!r} is already loaded")
        else:
            raise PluginLoadError(f"{plugin!r} is neither a Plugin subclass nor a Plugin")
        required = name in self.required
        activated = required or (self.default_active and type(instance).active_by_default)
        handle = PluginHandle(instance, required=required, activated=activated, threaded=self.threaded_calls)
        self._handles[name] = handle
        return handle

    def validate_params(self, plugin: type[Plugin], name: str, section: Any) -> Any:
        """``section`` validated into ``plugin.Params``, errors naming the layer that set the
        key (see the class docstring); :class:`PluginConfigError` when it is wrong."""
        prefix = f"{self._params_prefix}.{name}" if self._params_prefix else ""
        return validate_plugin_params(plugin, name, section, source=self._params_source, origins=self._params_origins,
                                      prefix=prefix)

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
        """The tactical plug-in ``name`` if loaded and usable, as a :class:`TacticalProxy`
        whose ``plan_subtrajectory`` runs under the planning budget."""
        handle = self._handles.get(name)
        if handle is None or not handle.usable or not isinstance(handle.plugin, TacticalPlugin):
            return None
        return TacticalProxy(self, handle)  # type: ignore[return-value]

    def unavailable_plugins(self) -> list[str]:
        """``"Name: reason"`` for every activated plug-in that cannot be used now
        (``GuidanceState.unavailable_plugins``)."""
        # A plug-in that just has nothing to do now (Yield without a conflict) says it is not
        # available without a reason: that is its normal judgement, not something to report.
        return [f"{h.name}: {h.unavailable_reason}" for h in self._handles.values()
                if h.activated and not h.usable and h.state is not PluginState.UNINITIALIZED
                and (h.fault or h.late is not None or h.state not in RUNNING_STATES or h.plugin.unavailable_reason)]

    # -- calls under a deadline ------------------------------------------------
    def planning_budget_for(self, handle: PluginHandle) -> float:
        """The plug-in's own ``planning_budget_s`` or the manager's (times ``budget_scale``)."""
        return (type(handle.plugin).planning_budget_s or self.planning_budget_s) * self.budget_scale

    def call(self, handle: PluginHandle, hook: str, fn: Callable[..., Any], args: tuple = (),
             budget_s: float | None = None, pending_event: bool = False) -> CallResult:
        """Run ``fn(*args)`` (plug-in code) on ``handle``'s worker within ``budget_s``.

        ``ok``/``raised`` are exactly what a direct call gives.  ``late`` marks the
        plug-in unavailable with its reason and an alert; ``busy`` means a late call of
        it is still running and nothing was called."""
        label = "planning call" if hook.startswith("plan_") else f"{hook} call"
        budget = self.planning_budget_for(handle) if budget_s is None else budget_s
        result = handle.worker.call(label, fn, args, budget)
        if result.outcome == LATE:
            handle.late = LateCall(result.record, hook, pending_event)  # type: ignore[arg-type]
            handle.overruns += 1
            handle.late_label = label
            self._alert(AlertLevel.WARNING, f"guidance plug-in {handle.name!r} marked unavailable: "
                                            f"{handle.late.reason}")
        elif result.outcome in (OK, RAISED) and handle.late is None and label == handle.late_label:
            handle.overruns = 0  # the kind of call that overran answered in time again
        return result

    def mark_late(self, handle: PluginHandle, hook: str, budget_s: float, elapsed_s: float) -> None:
        """Treat a call that already returned after ``elapsed_s`` as late (its result is
        discarded by the caller): unavailable, then the cooldown."""
        label = "planning call" if hook.startswith("plan_") else f"{hook} call"
        record = CallRecord(label, budget_s, 0.0)
        record.finished_s = elapsed_s
        record.done.set()
        handle.late = LateCall(record, hook, pending_event=False)
        handle.overruns += 1
        handle.late_label = label
        self._alert(AlertLevel.WARNING, f"guidance plug-in {handle.name!r} marked unavailable: {handle.late.reason}")

    def poll_late(self, now: float) -> None:
        """Bring late plug-ins forward: apply a late lifecycle hook's outcome once it
        returned, start the cooldown, and make the plug-in usable again after it."""
        for handle in self._handles.values():
            late = handle.late
            if late is None or not late.returned:
                continue
            if late.retry_at_s is None:
                cooldown = min(self.retry_cooldown_s * 2.0 ** max(handle.overruns - 1, 0), self.max_retry_cooldown_s)
                late.retry_at_s = now + cooldown
                self._alert(AlertLevel.CAUTION, f"guidance plug-in {handle.name!r}: {late.reason}; "
                                                f"may plan again in {cooldown:.1f} s")
                if late.pending_event:
                    self._finish_late_hook(handle, late)
            if handle.late is late and now >= late.retry_at_s:
                handle.late = None
                if handle.activated and handle.state is PluginState.INITIALIZED:
                    self._run_hook(handle, PluginEvent.RESUME, "resume")  # initialize was late

    # -- lifecycle -------------------------------------------------------------
    def _hook_budget(self, hook: str) -> float:
        return (self.loop_budget_s if hook == "loop" else self.lifecycle_budget_s) * self.budget_scale

    def _run_hook(self, handle: PluginHandle, event: PluginEvent, hook: str) -> bool:
        if handle.worker.busy:
            return False  # a late call still runs: the plug-in is not called twice at once
        handle.lifecycle.handle(event)
        result = self.call(handle, hook, getattr(handle.plugin, hook), (), self._hook_budget(hook),
                           pending_event=True)
        if result.outcome == LATE:
            return False  # stays in its transitional state until the hook returns (poll_late)
        if result.outcome == RAISED:
            self._hook_failed(handle, hook, result.error)  # type: ignore[arg-type]
            return False
        self._hook_done(handle)
        return True

    @staticmethod
    def _hook_done(handle: PluginHandle) -> None:
        if handle.state in (PluginState.INITIALIZING, PluginState.RESUMING, PluginState.SUSPENDING):
            handle.lifecycle.handle(PluginEvent.HOOK_DONE)

    def _hook_failed(self, handle: PluginHandle, hook: str, exc: BaseException) -> None:
        # plug-in code is untrusted: any error destroys it
        handle.fault = f"{hook} raised {type(exc).__name__}: {exc}"
        self._alert(AlertLevel.WARNING, f"guidance plug-in {handle.name!r} failed: {handle.fault}")
        if handle.state is not PluginState.DESTROYING:
            handle.lifecycle.handle(PluginEvent.HOOK_FAILED)
        if handle.state is PluginState.DESTROYING:
            self._terminate_hook(handle)

    def _finish_late_hook(self, handle: PluginHandle, late: LateCall) -> None:
        """A late lifecycle hook returned: apply its outcome as if it had been in time."""
        error = late.record.error
        if handle.state is PluginState.DESTROYED:
            return  # terminated meanwhile without waiting for it
        if late.hook == "terminate":
            handle.lifecycle.handle(PluginEvent.HOOK_FAILED if error is not None else PluginEvent.HOOK_DONE)
            handle.worker.stop()
        elif error is not None:
            self._hook_failed(handle, late.hook, error)
        else:
            self._hook_done(handle)

    def _terminate_hook(self, handle: PluginHandle) -> None:
        if handle.worker.busy:  # a late call still runs: terminate cannot run beside it
            if handle.late is not None:
                handle.late.pending_event = False
            handle.lifecycle.handle(PluginEvent.HOOK_FAILED)
            self._alert(AlertLevel.WARNING, f"guidance plug-in {handle.name!r}: terminate skipped, "
                                            f"{handle.late.reason if handle.late else 'a late call is still running'}")
            handle.worker.stop()
            return
        result = self.call(handle, "terminate", handle.plugin.terminate, (), self._hook_budget("terminate"),
                           pending_event=True)
        if result.outcome == LATE:
            return  # DESTROYING until it returns (poll_late)
        if result.outcome == RAISED:
            handle.lifecycle.handle(PluginEvent.HOOK_FAILED)
            self._alert(AlertLevel.WARNING, f"guidance plug-in {handle.name!r}: terminate raised {result.error}")
        else:
            handle.lifecycle.handle(PluginEvent.HOOK_DONE)
        handle.worker.stop()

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
        if handle.worker.busy:
            return f"plug-in {name!r} is still running a late call ({handle.unavailable_reason}); try again later"
        handle.activated = active
        if active:
            handle.fault = ""
            if handle.lifecycle.can(PluginEvent.RESUME):
                self._run_hook(handle, PluginEvent.RESUME, "resume")
        elif handle.lifecycle.can(PluginEvent.SUSPEND):
            self._run_hook(handle, PluginEvent.SUSPEND, "suspend")
        return ""

    def tick(self, now: float) -> None:
        """Bring late plug-ins forward (:meth:`poll_late`), then run the ``loop`` hook of
        every running plug-in whose period has elapsed (a late one is skipped)."""
        self.poll_late(now)
        for handle in self._handles.values():
            if not handle.activated or handle.state not in RUNNING_STATES or handle.late is not None:
                continue
            if handle.next_loop_s is not None and now < handle.next_loop_s:
                continue
            period = max(float(type(handle.plugin).loop_period_s), 1e-3)
            handle.next_loop_s = now + period if handle.next_loop_s is None else max(handle.next_loop_s + period, now)
            self._run_hook(handle, PluginEvent.LOOP, "loop")

    def terminate_all(self) -> None:
        """Terminate every live plug-in (idempotent).  A plug-in still running a late call
        is not called again: it goes to DESTROYED without ``terminate``, with an alert."""
        for handle in self._handles.values():
            if handle.state is PluginState.DESTROYED:
                continue
            if handle.state is PluginState.UNINITIALIZED:
                handle.lifecycle.handle(PluginEvent.TERMINATE)
                continue
            if handle.lifecycle.can(PluginEvent.TERMINATE):
                handle.lifecycle.handle(PluginEvent.TERMINATE)
                self._terminate_hook(handle)
            elif handle.worker.busy and handle.late is not None:
                # stuck in a transitional state behind a late hook (or a late terminate)
                late = handle.late
                late.pending_event = False
                if handle.state is not PluginState.DESTROYING:
                    handle.lifecycle.handle(PluginEvent.HOOK_FAILED)
                handle.lifecycle.handle(PluginEvent.HOOK_FAILED)
                self._alert(AlertLevel.WARNING, f"guidance plug-in {handle.name!r}: terminate skipped, "
                                                f"{late.reason}")
                handle.worker.stop()

    # -- faults ----------------------------------------------------------------
    def mark_faulted(self, name: str, reason: str) -> None:
        """Mark ``name`` unavailable after it misbehaved while planning, with an alert."""
        handle = self.handle(name)
        handle.fault = reason
        self._alert(AlertLevel.WARNING, f"guidance plug-in {name!r} marked unavailable: {reason}")


__all__ = ["PluginInfo", "PluginHandle", "PluginManager", "LateCall", "TacticalProxy", "ServicesFactory",
           "AlertSink"]
