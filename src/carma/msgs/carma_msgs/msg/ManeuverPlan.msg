# One maneuver of a TrajectoryPlan.
uint8 LONGITUDINAL=0
uint8 LATERAL=1
uint8 COMPLEX=2
uint8 dimension
string kind                # SpeedUp, SlowDown, SteadySpeed, LaneKeeping, LaneChange, or the complex class
string planner             # plug-in that planned it
float64 start_dist_m
float64 end_dist_m
float64 start_speed_mps    # longitudinal and complex; NaN for lateral
float64 end_speed_mps      # NaN where unknown (lateral, complex)
int8 start_lane            # lateral and complex; -1 for longitudinal
int8 end_lane
