# Simulated device bus: another road user as the host's sensors could see it,
# in the host body frame (x forward, y left), ground truth without sensor effects.
uint32 id
float64 x_m
float64 y_m
float64 vx_mps             # velocity relative to the host, host body frame
float64 vy_mps
float64 length_m
float64 width_m
float64 heading_rad        # relative to the host's heading
uint8 object_class         # see ExternalObject constants
bool connected
string vehicle_id
