# One iteration's figures of merit (topic /buvc/metrics); NaN where not known.
float64 stamp                    # time (s): simulated time, or wall time on robots
uint32 iteration
float64 cost                     # coverage cost F of the partition
float64 coverage_cost            # cost over the whole free space (capped at the range)
float64 mean_position_error      # mean |p_i - c_i| (m)
float64 min_pair_gap             # smallest |p_i - p_j| - r_i - r_j (m)
float64 min_obstacle_clearance   # smallest distance to an obstacle or wall minus r_i (m)
uint32 clipped                   # robots whose step was shortened for safety
