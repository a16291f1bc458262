# Bytes to or from a V2X radio: /<vehicle>/drivers/comms/outbound (to the drivers) and
# /<vehicle>/drivers/comms/inbound (from the drivers).
std_msgs/Header header
uint32 psid
string channel             # "dsrc" (broadcast) or "cellular" (point-to-point)
string peer_id             # cellular: the peer; dsrc: empty outbound, the sender inbound
uint8[] payload
