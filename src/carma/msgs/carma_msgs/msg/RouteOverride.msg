# An infrastructure instruction that modifies the route: /<vehicle>/environment/route_overrides.
# In force over [start_downtrack_m, end_downtrack_m) while the clock is before expiry_s.
# A new override with the same id replaces the old one; CANCEL removes it.
uint8 CANCEL=0
uint8 VARIABLE_SPEED_LIMIT=1
uint8 ADVISORY=2
uint8 LANE_CLOSURE=3
std_msgs/Header header
string id
uint8 type
string route_name             # empty: applies to whichever route is active
float64 start_downtrack_m
float64 end_downtrack_m
float64 speed_limit_mps       # VARIABLE_SPEED_LIMIT: the limit; ADVISORY: advisory speed, 0 = none
uint8[] closed_lanes          # LANE_CLOSURE: lane indices, 0 = rightmost
float64 expiry_s              # absolute time on the context clock, seconds
string source                 # who sent it (e.g. speed harmonization server)
string message                # advisory text
