"""The plug-in lifecycle state machine (CARMA v2 names).

States::

    UNINITIALIZED -INITIALIZE-> INITIALIZING -HOOK_DONE-> INITIALIZED
    INITIALIZED / SUSPENDED -RESUME-> RESUMING -HOOK_DONE-> RESUMED -LOOP-> LOOPING
    RESUMED / LOOPING -SUSPEND-> SUSPENDING -HOOK_DONE-> SUSPENDED
    any live state -TERMINATE-> DESTROYING -HOOK_DONE/HOOK_FAILED-> DESTROYED

The transitional states (INITIALIZING, RESUMING, SUSPENDING, DESTROYING) last while
the plug-in's hook runs; HOOK_DONE or HOOK_FAILED ends them.  A failed hook sends the
plug-in to DESTROYING (its ``terminate`` still runs).  LOOPING is the steady running
state: each LOOP event while LOOPING runs the ``loop`` hook once more.  Any other
(state, event) pair is refused with :class:`PluginLifecycleError`.
"""

from __future__ import annotations

import enum

from carma.guidance.errors import PluginLifecycleError


class PluginState(enum.Enum):
    """Lifecycle states of a guidance plug-in."""

    UNINITIALIZED = "UNINITIALIZED"
    INITIALIZING = "INITIALIZING"
    INITIALIZED = "INITIALIZED"
    RESUMING = "RESUMING"
    RESUMED = "RESUMED"
    LOOPING = "LOOPING"
    SUSPENDING = "SUSPENDING"
    SUSPENDED = "SUSPENDED"
    DESTROYING = "DESTROYING"
    DESTROYED = "DESTROYED"


class PluginEvent(enum.Enum):
    """Events of the plug-in lifecycle: manager commands and hook outcomes."""

    INITIALIZE = "INITIALIZE"
    RESUME = "RESUME"
    LOOP = "LOOP"
    SUSPEND = "SUSPEND"
    TERMINATE = "TERMINATE"
    HOOK_DONE = "HOOK_DONE"
    HOOK_FAILED = "HOOK_FAILED"


S, E = PluginState, PluginEvent

#: The complete transition table; pairs not listed are refused.
PLUGIN_TRANSITIONS: dict[tuple[PluginState, PluginEvent], PluginState] = {
    (S.UNINITIALIZED, E.INITIALIZE): S.INITIALIZING,
    (S.UNINITIALIZED, E.TERMINATE): S.DESTROYED,  # never started: nothing to clean up
    (S.INITIALIZING, E.HOOK_DONE): S.INITIALIZED,
    (S.INITIALIZING, E.HOOK_FAILED): S.DESTROYING,
    (S.INITIALIZED, E.RESUME): S.RESUMING,
    (S.INITIALIZED, E.TERMINATE): S.DESTROYING,
    (S.RESUMING, E.HOOK_DONE): S.RESUMED,
    (S.RESUMING, E.HOOK_FAILED): S.DESTROYING,
    (S.RESUMED, E.LOOP): S.LOOPING,
    (S.RESUMED, E.SUSPEND): S.SUSPENDING,
    (S.RESUMED, E.TERMINATE): S.DESTROYING,
    (S.LOOPING, E.LOOP): S.LOOPING,
    (S.LOOPING, E.HOOK_FAILED): S.DESTROYING,
    (S.LOOPING, E.SUSPEND): S.SUSPENDING,
    (S.LOOPING, E.TERMINATE): S.DESTROYING,
    (S.SUSPENDING, E.HOOK_DONE): S.SUSPENDED,
    (S.SUSPENDING, E.HOOK_FAILED): S.DESTROYING,
    (S.SUSPENDED, E.RESUME): S.RESUMING,
    (S.SUSPENDED, E.TERMINATE): S.DESTROYING,
    (S.DESTROYING, E.HOOK_DONE): S.DESTROYED,
    (S.DESTROYING, E.HOOK_FAILED): S.DESTROYED,
}

del S, E

#: States in which a plug-in may be asked to plan.
RUNNING_STATES = frozenset({PluginState.RESUMED, PluginState.LOOPING})


def next_plugin_state(state: PluginState, event: PluginEvent) -> PluginState:
    """The state after ``event`` in ``state``; raises PluginLifecycleError if not allowed."""
    try:
        return PLUGIN_TRANSITIONS[(state, event)]
    except KeyError:
        raise PluginLifecycleError(f"plug-in lifecycle: event {event.value} is not allowed in state {state.value}") from None


class PluginLifecycle:
    """Holds one plug-in's lifecycle state and applies events to it."""

    def __init__(self, name: str) -> None:
        self.name = name
        self._state = PluginState.UNINITIALIZED

    @property
    def state(self) -> PluginState:
        """Current lifecycle state."""
        return self._state

    def handle(self, event: PluginEvent) -> PluginState:
        """Apply ``event``; return the new state."""
        try:
            self._state = next_plugin_state(self._state, event)
        except PluginLifecycleError as exc:
            raise PluginLifecycleError(f"plug-in {self.name!r}: {exc}") from None
        return self._state

    def can(self, event: PluginEvent) -> bool:
        """True when ``event`` is allowed now."""
        return (self._state, event) in PLUGIN_TRANSITIONS


__all__ = [
    "PluginState",
    "PluginEvent",
    "PLUGIN_TRANSITIONS",
    "RUNNING_STATES",
    "next_plugin_state",
    "PluginLifecycle",
]
