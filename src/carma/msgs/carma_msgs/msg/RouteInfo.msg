# A route available in the route store (answer of get_available_routes).
string name
string description
float64 length_m
uint32 waypoint_count
float64 start_latitude_deg
float64 start_longitude_deg
float64 end_latitude_deg
float64 end_longitude_deg
