# An ECEF position of a mobility message, metres.  known=false when J2735 marks it unavailable.
float64 ecef_x_m
float64 ecef_y_m
float64 ecef_z_m
bool known
uint64 timestamp_ms               # ms since the Unix epoch
