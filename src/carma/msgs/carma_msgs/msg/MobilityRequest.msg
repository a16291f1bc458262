# A cooperative-maneuver request (J2735 messageId 240): .../environment/mobility_request_{inbound,outbound}.
uint8 PLAN_UNKNOWN=0
uint8 PLAN_CHANGE_LANE_LEFT=1
uint8 PLAN_CHANGE_LANE_RIGHT=2
uint8 PLAN_JOIN_PLATOON_AT_REAR=3
uint8 PLAN_PLATOON_FOLLOWER_JOIN=4
uint8 PLAN_JOIN_PLATOON_FROM_FRONT=5
uint8 PLAN_PLATOON_FRONT_JOIN=6
uint8 PLAN_CUT_IN_FROM_SIDE=7
uint8 PLAN_PLATOON_CUT_IN_JOIN=8
uint8 PLAN_STOP_CREATE_GAP=9
uint8 PLAN_CUT_IN_FRONT_DONE=10
uint8 PLAN_CUT_IN_MID_OR_REAR_DONE=11
uint8 PLAN_PLATOON_DEPARTURE=12
uint8 PLAN_DELETE_MEMBER=13
MobilityHeader m_header
string strategy                   # e.g. Carma/Platooning
uint8 plan_type
uint16 urgency                    # 0..1000
MobilityLocation location
string strategy_params
bool has_trajectory
MobilityLocation trajectory_start
MobilityLocation[] trajectory     # absolute ECEF points 0.1 s apart after trajectory_start
bool has_expiration
uint64 expiration_ms
