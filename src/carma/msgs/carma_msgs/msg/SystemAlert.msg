# System-wide alert, published on /<vehicle>/system_alert.
uint8 CAUTION=1
uint8 WARNING=2
uint8 FATAL=3
uint8 NOT_READY=4
uint8 DRIVERS_READY=5
uint8 SHUTDOWN=6
std_msgs/Header header
uint8 type
string source          # node that raised it
string description
