# One control sphere of the robot (SPEC section 3). World = robot base frame, metres.
string name
# Minimum distance from the sphere surface to an obstacle pixel within rho [m]; NaN when none.
float64 min_distance_m
# Closest obstacle point, world frame [m] (zero when min_distance_m is NaN).
geometry_msgs/Point closest_point_in_world
# Repulsive velocity, world frame [m/s] (zero when min_distance_m is NaN).
geometry_msgs/Vector3 repulsive_in_world
# Estimated obstacle velocity, world frame [m/s] (zero when unknown).
geometry_msgs/Vector3 obstacle_velocity_in_world
# Obstacle pixels within rho of the sphere surface.
uint32 pixels_in_range
