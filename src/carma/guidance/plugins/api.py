"""Plug-in base classes and planning responses (seed: Guidance.Plug-ins, Guidance API).

A plug-in subclasses :class:`StrategicPlugin` (asked by the arbitrator to fill parts
of each new trajectory) and/or :class:`TacticalPlugin` (asked by other plug-ins to
plan a piece of a trajectory, e.g. a lane change).  It overrides only the hooks it
needs; the manager drives the lifecycle, measures time budgets and catches errors.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any, ClassVar

from carma.guidance.errors import PluginError
from carma.guidance.plugins.params import validate_plugin_params
from carma.guidance.plugins.services import PluginServices
from carma.guidance.trajectory import Trajectory


@dataclass(frozen=True)
class PlanResponse:
    """What a strategic plug-in asks of the arbitrator after planning.

    Attributes:
        delayed_replan_ms: replan in this many milliseconds (e.g. waiting for a
            negotiation); the arbitrator keeps the current plan until then.
        longer_trajectory_to_m: the plug-in needs the trajectory to reach this
            downtrack [m]; the arbitrator replans with the longer horizon.
        higher_priority: the plug-in wants to be called before the others next time.
    """

    delayed_replan_ms: int | None = None
    longer_trajectory_to_m: float | None = None
    higher_priority: bool = False

    def __post_init__(self) -> None:
        if self.delayed_replan_ms is not None and (
            not isinstance(self.delayed_replan_ms, int) or self.delayed_replan_ms < 0
        ):
            raise PluginError(f"PlanResponse.delayed_replan_ms must be an int >= 0, got {self.delayed_replan_ms!r}")
        if self.longer_trajectory_to_m is not None and not math.isfinite(self.longer_trajectory_to_m):
            raise PluginError(f"PlanResponse.longer_trajectory_to_m must be finite, got {self.longer_trajectory_to_m}")

    @property
    def has_requests(self) -> bool:
        """True when the response asks for anything."""
        return (
            self.delayed_replan_ms is not None or self.longer_trajectory_to_m is not None or self.higher_priority
        )


#: The response that asks for nothing.
NO_REQUESTS = PlanResponse()


class Plugin:
    """Base of every guidance plug-in.

    Class attributes a plug-in sets: ``name`` (unique; defaults to the class name),
    ``version``, ``description``, ``planning_budget_s`` (override of the guidance-wide
    budget, None to use it), ``loop_period_s`` (how often ``loop`` runs), ``Params`` and
    ``active_by_default``.

    Parameters.  ``Params`` is a dataclass of the plug-in's parameters (SI units in the
    names; ``min`` / ``max`` / ``choices`` / ``unit`` / ``help`` in field metadata, as in
    :mod:`carma.core.params`).  Guidance validates the plug-in's section of its
    configuration (``plugin_params: {<name>: {...}}``) into it when it loads the plug-in --
    an unknown key, a wrong type, an out-of-range or non-finite number stops guidance with
    one line naming the file or ``--set`` argument and the key -- and the plug-in reads
    the instance as ``self.params`` (``services.params`` is the same object).  A plug-in
    built by hand (in a test) gets the same validation here, from ``services.params``.
    Without ``Params``, ``self.params`` is the section as a read-only mapping.

    Hooks, all optional, called by the plug-in manager:
        ``initialize()`` once at startup (acquire resources, register mobility handlers);
        ``resume()`` when the operator activates it;
        ``loop()`` every ``loop_period_s`` while active (judge availability here);
        ``suspend()`` when the operator deactivates it or guidance disengages;
        ``terminate()`` at shutdown.
    A hook that raises puts the plug-in in DESTROYING/DESTROYED, with an alert.

    Availability is the plug-in's own judgement of whether it can work right now: call
    ``self.set_available(...)``.  Only active *and* available plug-ins are asked to plan.
    """

    name: ClassVar[str] = ""
    version: ClassVar[str] = "0.0.0"
    description: ClassVar[str] = ""
    planning_budget_s: ClassVar[float | None] = None
    loop_period_s: ClassVar[float] = 0.1
    #: The parameters dataclass (None: the plug-in takes no declared parameters).
    Params: ClassVar[type | None] = None
    #: False: the plug-in loads but starts deactivated until the operator activates it
    #: (``set_plugin_activation``), e.g. one that changes how the vehicle drives with others.
    active_by_default: ClassVar[bool] = True

    def __init__(self, services: PluginServices) -> None:
        if not isinstance(services, PluginServices):
            raise PluginError(f"{type(self).__name__}: services must be PluginServices, got {type(services).__name__}")
        self.services = services
        #: The validated parameters: an instance of ``Params`` (see the class docstring).
        self.params: Any = validate_plugin_params(type(self), self.plugin_name(), services.params)
        services.params = self.params
        self._available = False

    @classmethod
    def plugin_name(cls) -> str:
        """The registered name: ``name`` if set, else the class name."""
        return cls.name or cls.__name__

    @property
    def available(self) -> bool:
        """The plug-in's own judgement that it can plan now."""
        return self._available

    def set_available(self, available: bool, reason: str = "") -> None:
        """Declare whether the plug-in can plan now; ``reason`` says why not (one line, shown
        to the operator in ``GuidanceState.unavailable_plugins``)."""
        self._available = bool(available)
        self._unavailable_reason = "" if self._available else str(reason)

    @property
    def unavailable_reason(self) -> str:
        """Why the plug-in said it cannot plan now ("" when it can or gave no reason)."""
        return getattr(self, "_unavailable_reason", "")

    # hooks
    def initialize(self) -> None:
        """Called once after construction."""

    def resume(self) -> None:
        """Called when the plug-in is activated."""

    def loop(self) -> None:
        """Called periodically while active."""

    def suspend(self) -> None:
        """Called when the plug-in is deactivated."""

    def terminate(self) -> None:
        """Called once at shutdown."""


class StrategicPlugin(Plugin, ABC):
    """A plug-in the arbitrator asks to contribute to each new trajectory."""

    @abstractmethod
    def plan_trajectory(self, trajectory: Trajectory, expected_entry_speed_mps: float) -> PlanResponse | None:
        """Add maneuvers where this plug-in wants them; return requests (or None for none).

        ``trajectory`` already holds what higher-priority plug-ins planned; use
        ``trajectory.free_spans(...)`` and ``trajectory.add_maneuver(...)``.
        ``expected_entry_speed_mps`` is the speed planned at ``trajectory.start_dist_m``.
        """


class TacticalPlugin(Plugin, ABC):
    """A plug-in other plug-ins ask to plan one piece of a trajectory (e.g. a lane change)."""

    @abstractmethod
    def plan_subtrajectory(self, trajectory: Trajectory, start_dist_m: float, end_dist_m: float,
                           target_lane: int | None = None) -> bool:
        """Plan within ``[start_dist_m, end_dist_m]`` of ``trajectory``; True when it did.

        ``target_lane`` is the lane the caller wants to reach (0 = rightmost), for
        lateral tactical plug-ins; None lets the plug-in decide (e.g. from the route).
        Plug-ins that have no use for it ignore it.
        """

    def pending_delay_ms(self) -> int | None:
        """While the plug-in waits on something (a negotiation, a retry delay): in how many
        ms asking it again is useful, so the caller can ask for a delayed replan.  None
        when it is not waiting (the default)."""
        return None


__all__ = ["PlanResponse", "NO_REQUESTS", "Plugin", "StrategicPlugin", "TacticalPlugin"]
