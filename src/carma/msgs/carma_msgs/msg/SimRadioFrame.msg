# Simulated device bus: bytes on the air.  Drivers publish on /sim/radio/tx; the world's
# channel model delivers on /<vehicle>/sim/radio/rx after loss and latency.
uint8 CHANNEL_DSRC=0
uint8 CHANNEL_CELLULAR=1
std_msgs/Header header
uint8 channel
string sender_id
string target_id           # cellular: the peer; DSRC: empty (broadcast)
uint32 psid
uint8[] payload
