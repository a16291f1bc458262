# Route worker events: /<vehicle>/environment/route_event.
uint8 ROUTES_LOADED=0
uint8 ROUTE_SELECTED=1
uint8 ROUTE_STARTED=2
uint8 ROUTE_COMPLETED=3
uint8 LEFT_ROUTE=4
uint8 ROUTE_ABORTED=5
std_msgs/Header header
uint8 event
string route_name
float64 downtrack_m           # NaN when no position was known
string description
