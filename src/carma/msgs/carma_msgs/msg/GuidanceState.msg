# Guidance state: /<vehicle>/guidance/state, on every change and every state_period_s.
uint8 STARTUP=0
uint8 DRIVERS_READY=1
uint8 ACTIVE=2
uint8 ENGAGED=3
uint8 INACTIVE=4
uint8 SHUTDOWN=5
std_msgs/Header header
uint8 state
string state_name              # the GuidanceState name, e.g. ENGAGED
string arbitrator_state        # e.g. AWAITING_REPLAN
float64 horizon_m              # current planning horizon length
string[] usable_plugins        # active and available strategic plug-ins, in planning order
string[] unavailable_plugins   # active plug-ins that are not available now, "Name: reason"
string longitudinal_maneuver   # kind of the maneuver executing now, empty when none
string lateral_maneuver
string message                 # last notable event (engage refused, planning failed, ...)
string engage_blocker          # why guidance cannot engage now (empty: it can)
bool takeover_requested        # guidance has asked the operator to take control
uint32 planning_failures       # planning attempts that failed since start-up
uint32 safety_interventions    # forward-collision guard interventions since start-up
