# A verified trajectory from the arbitrator: /<vehicle>/guidance/plan, once per new plan.
std_msgs/Header header
string route_name
float64 start_dist_m
float64 end_dist_m
float64 entry_speed_mps
string reason              # INITIAL_PLANNING, NORMAL_REPLANNING, REPLAN_DUE_TO_FAILED_TRAJECTORY, ...
uint32 attempts
float64 planning_time_s    # wall time spent planning (monotonic), not simulated time
bool queued                # true: starts when the current trajectory ends; false: runs now
string[] planners          # plug-ins that contributed, in planning order
ManeuverPlan[] maneuvers
