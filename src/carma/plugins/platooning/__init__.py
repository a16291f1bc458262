"""Platooning (issue 11): CARMA v2's platooning strategy, in pieces that are pure and
testable on their own before the plug-in binds them to guidance.

* :mod:`carma.plugins.platooning.control` -- the gap policy and the CACC law a follower
  runs, with its string-stability analysis (docs/PLATOONING.md);
* :mod:`carma.plugins.platooning.operations` -- the ``Carma/Platooning`` STATUS, INFO,
  join-request and departure parameter strings, formatted and strictly parsed;
* :mod:`carma.plugins.platooning.states` -- the five CARMA v2 states and their transitions;
* :mod:`carma.plugins.platooning.roster` -- the members in order, with member timeouts;
* :mod:`carma.plugins.platooning.negotiation` -- one vehicle's side of the join-at-rear
  negotiation and of leaving; each decision returns what to send.

Work in progress: the guidance plug-in that uses them is not registered yet.
"""
