# An instruction for the operator (human driver), shown by the Operator UI and obeyed by
# the simulated human.  Published on /<vehicle>/ui/instructions.
uint8 INFO=0
uint8 ACK_REQUIRED=1
uint8 NO_ACK_REQUIRED=2
uint8 ACTION_NONE=0
uint8 ACTION_LANE_CHANGE_LEFT=1
uint8 ACTION_LANE_CHANGE_RIGHT=2
uint8 ACTION_TAKE_CONTROL=3
std_msgs/Header header
uint8 type
uint8 action
string source
string msg
uint32 id                 # > 0 on ACK_REQUIRED: the acknowledgement names it (0: none awaited)
string response_service   # where the operator acknowledges it (carma_msgs/AcknowledgeInstruction); empty: nowhere
