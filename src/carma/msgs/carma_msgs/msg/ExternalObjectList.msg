# /<vehicle>/environment/tracked_objects
std_msgs/Header header
ExternalObject[] objects
