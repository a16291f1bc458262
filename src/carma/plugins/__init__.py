"""The built-in guidance plug-ins.

Each is written against the public plug-in API (:mod:`carma.guidance.plugins`) and the
message types (:mod:`carma.msgs`) only -- what a third-party author can do: its parameters
are a ``Params`` dataclass the plug-in manager validates, read as ``self.params``.  They
are registered in ``carma.guidance.plugins.registry.BUILTIN_PLUGINS`` and imported only
when loaded:

* ``Cruising``       (:mod:`carma.plugins.cruising`) -- speed-limit profile, longitudinal
* ``RouteFollowing`` (:mod:`carma.plugins.route_following`) -- lane keeping, route lane changes
* ``LaneChange``     (:mod:`carma.plugins.lane_change`) -- tactical, negotiated lane change
* ``Yield``          (:mod:`carma.plugins.yield_`) -- slows down around detected conflicts
"""
