# A robot's broadcast to its neighbours (topic /buvc/state): the inputs of their cells.
int32 id
float64[2] position      # x, y (m, map frame on real robots)
float64[2] velocity      # vx, vy (m/s)
float64 radius           # body radius r_i >= 0 (m)
float64 uncertainty      # positioning-uncertainty factor lambda_i in [0, 1]
uint32 seq               # sender's sequence number
float64 stamp            # sender's time (s)
