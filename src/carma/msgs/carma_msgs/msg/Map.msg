# Intersection geometry received over V2X: /<vehicle>/environment/map_inbound.
std_msgs/Header header
MapIntersection[] intersections
