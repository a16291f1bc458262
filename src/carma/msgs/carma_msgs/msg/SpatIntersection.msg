# One intersection of a SPAT.
uint16 intersection_id
uint16 region                     # 0 when absent
uint8 revision
uint32 minute_of_year
bool minute_of_year_known
uint16 timestamp_ms               # ms within the minute
bool timestamp_known
SpatSignal[] signals
