# The route a vehicle follows and the infrastructure overrides in force on it:
# /<vehicle>/environment/active_route, from the route node (the only subscriber of route_overrides).
# Sent whenever a route is selected or deselected or its overrides change (revision + 1), and
# again every republish_period_s with the same revision. Core has no latched (transient-local)
# QoS, so the periodic re-send is what lets a late joiner catch up; a consumer skips a revision it
# already has. Everything needed to rebuild the route is here (carma.environment.route.active:
# route_from_active); in one process the route store's shared route is used instead.
std_msgs/Header header
string route_name                 # empty: no route selected (waypoints and overrides empty)
uint32 revision                   # +1 on every change of route or overrides; unchanged when re-sent
string route_directory            # the route store the route came from (resolved path)
string route_file                 # the route file (as the store loaded it)
string description
ActiveRouteWaypoint[] waypoints   # segment i joins waypoints i and i+1 and has waypoint i's properties
RouteOverride[] overrides         # in force on this route (held until expiry_s), in arrival order
