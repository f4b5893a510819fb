# A lifecycle order (topic /buvc/control): start, stop (hold position) or kill (exit).
string KIND_START="start"
string KIND_STOP="stop"
string KIND_KILL="kill"
int32 ALL_ROBOTS=-1
string kind
int32 id                 # a robot id, or -1 for every robot
float64 stamp
