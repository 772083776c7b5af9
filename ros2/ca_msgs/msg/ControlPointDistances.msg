# Distances of every control point for one depth frame (stamp = capture time,
# frame_id = world).
std_msgs/Header header
ca_msgs/ControlPointDistance[] points
