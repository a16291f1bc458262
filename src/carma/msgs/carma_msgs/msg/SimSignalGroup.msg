# One signal group (movement) of a simulated intersection.
# state numbers follow J2735 MovementPhaseState: 1 dark, 3 stop-and-remain (red),
# 6 protected-movement-allowed (green), 8 protected-clearance (yellow).
uint8 STATE_DARK=1
uint8 STATE_RED=3
uint8 STATE_GREEN=6
uint8 STATE_YELLOW=8
uint8 group_id
uint8 state
float64 time_to_change_s   # until this group's state next changes (fixed-time plan: exact)
int8[] lanes               # road lanes whose stop line it controls (0 = rightmost)
float64 stop_line_latitude_deg
float64 stop_line_longitude_deg
float64 stop_line_downtrack_m
