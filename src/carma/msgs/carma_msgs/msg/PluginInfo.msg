# One guidance plug-in as the operator UI shows it (answer of get_plugins).
string name
string version
string description
string state           # lifecycle: UNINITIALIZED ... LOOPING, SUSPENDED, DESTROYED
bool activated         # operator's choice
bool available         # the plug-in's own judgement, false while faulted
bool required          # cannot be deactivated
bool strategic
bool tactical
string fault           # why it was marked unavailable or destroyed, empty when healthy
