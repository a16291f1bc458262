# One external object in route space (from the roadway node).
uint32 id                      # static id from sensor fusion
string bsm_id
string static_id
uint8 object_class             # ExternalObject CLASS_* constants
uint8 sources                  # ExternalObject SOURCE_* bits
bool connected                 # heard over V2X
float64 downtrack_m            # of the object's centre
float64 crosstrack_m           # positive left
float64 downtrack_variance_m2
float64 crosstrack_variance_m2
int8 lane_index                # 0 = rightmost, -1 outside the roadbed
float64 length_m               # extent along the route
float64 width_m                # extent across the route
float64 speed_mps              # velocity component along the route (negative: oncoming)
float64 crosstrack_speed_mps   # velocity component across the route (positive: moving left)
float64 relative_downtrack_m   # object downtrack minus host downtrack (centre to centre)
float64 gap_m                  # bumper-to-bumper distance along the route (negative: overlap)
