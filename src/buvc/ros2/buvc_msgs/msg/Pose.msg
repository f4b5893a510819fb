# The world's measurement of one robot (topic /buvc/pose).
int32 id
float64[2] position
float64 heading          # rad
float64 stamp            # world time (s)
uint32 seq               # world step
float64[2] velocity
