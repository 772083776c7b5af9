# Simulator ground truth for one control cycle; distances in metres between the
# robot collision geometry and each obstacle, negative = penetration, NaN = absent.
std_msgs/Header header
float64 human_m
float64 ball_m
float64 table_m
float64 floor_m
bool collision
