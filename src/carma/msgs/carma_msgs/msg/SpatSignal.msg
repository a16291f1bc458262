# One signal group's current phase from a SPAT, times in seconds of the UTC hour.
uint8 signal_group
string event_state                # J2735 MovementPhaseState name, e.g. protected-Movement-Allowed
float64 min_end_s                 # TimeMark / 10 (seconds after the start of the current UTC hour)
bool min_end_known
float64 max_end_s
bool max_end_known
float64 likely_end_s
bool likely_end_known
