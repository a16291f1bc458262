"""Platooning: CARMA v2's platooning strategy as a guidance plug-in (docs/PLATOONING.md).

* :mod:`carma.plugins.platooning.plugin` -- the ``Platooning`` plug-in that binds the rest to
  guidance: STATUS / INFO broadcasting, the negotiation over the mobility router, leaving;
* :mod:`carma.plugins.platooning.following` -- a member's following bound to the platform:
  whom to follow, the radar check, the complex maneuver that sends the command, the guard's
  cooperative envelope, what STATUS reports;
* :mod:`carma.plugins.platooning.follower` -- what a member runs: CACC, closing, ACC fallback;
* :mod:`carma.plugins.platooning.control` -- the gap policy, the leader choice (LF/PF/APF) and
  the CACC law, with its string-stability analysis;
* :mod:`carma.plugins.platooning.negotiation` -- one vehicle's side of the join-at-rear
  negotiation and of leaving; each decision returns what to send;
* :mod:`carma.plugins.platooning.states` -- the five CARMA v2 states and their transitions;
* :mod:`carma.plugins.platooning.roster` -- the members in order, with member timeouts;
* :mod:`carma.plugins.platooning.operations` -- the ``Carma/Platooning`` STATUS, INFO,
  join-request and departure parameter strings, formatted and strictly parsed;
* :mod:`carma.plugins.platooning.params` -- the plug-in's parameters;
* :mod:`carma.plugins.platooning.reporting` -- the info and event topics it publishes.

Everything but ``plugin`` and ``following`` is pure and takes time as an argument.
"""
