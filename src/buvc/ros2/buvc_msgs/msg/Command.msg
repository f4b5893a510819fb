# An agent's order for its robot (topic /buvc/cmd).
int32 id
float64[2] target        # point to drive to (centroid or substitute target)
float64[2] velocity      # commanded velocity
float64 stamp
uint32 seq               # usually the Pose.seq it answers
