"""Platooning (issue 11): CARMA v2's platooning strategy, in pieces that are pure and
testable on their own before the plug-in binds them to guidance.

* :mod:`carma.plugins.platooning.control` -- the gap policy and the CACC law a follower
  runs, with its string-stability analysis (docs/PLATOONING.md);
* :mod:`carma.plugins.platooning.negotiation` -- the platoon states, the roster with member
  timeouts, the join-at-rear negotiation and the STATUS / INFO operation parameters.

Work in progress: the guidance plug-in that uses them is not registered yet.
"""
