# One intersection of a MAP.
uint16 intersection_id
uint16 region
uint8 revision
float64 ref_latitude_deg
float64 ref_longitude_deg
float64 ref_elevation_m
bool ref_elevation_known
float64 lane_width_m
MapLane[] lanes
