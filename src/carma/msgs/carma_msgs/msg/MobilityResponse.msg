# The answer to a MobilityRequest (J2735 messageId 241).
uint8 REASON_NONE=255
uint8 REASON_UNKNOWN=0
uint8 REASON_ACCEPTED=1
uint8 REASON_SAFETY_VIOLATION=2
uint8 REASON_INSUFFICIENT_TIME=3
uint8 REASON_PLAN_CONFLICT=4
uint8 REASON_OTHERWISE_ENGAGED=5
uint8 REASON_INSUFFICIENT_URGENCY=6
uint8 REASON_PLAN_UNCLEAR=7
uint8 REASON_OTHER=8
uint8 REPEAT_NONE=255
uint8 REPEAT_UNKNOWN=0
uint8 REPEAT_REQUEST_AGAIN=1
uint8 REPEAT_NEVER_REQUEST_AGAIN=2
MobilityHeader m_header
uint16 urgency
bool is_accepted
uint8 plan_type                   # MobilityRequest.PLAN_*
uint8 reason                      # REASON_NONE when absent
uint8 repeat                      # REPEAT_NONE when absent
