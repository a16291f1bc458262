# Signal phase and timing received over V2X: /<vehicle>/environment/spat_inbound.
std_msgs/Header header
SpatIntersection[] intersections
