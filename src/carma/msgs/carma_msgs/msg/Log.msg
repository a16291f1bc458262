# One log record (the rosout role).  Levels follow rcl_interfaces/Log.
uint8 DEBUG=10
uint8 INFO=20
uint8 WARN=30
uint8 ERROR=40
uint8 FATAL=50
builtin_interfaces/Time stamp
uint8 level
string name            # fully qualified node name
string msg
