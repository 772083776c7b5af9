# One control cycle of the daemon (SPEC section 5). World = robot base frame.
# Bits of fault_bits (a cycle may have several):
uint32 FAULT_STALE_SENSOR=1
uint32 FAULT_PERCEPTION_OVERRUN=2
uint32 FAULT_NAN=4
uint32 FAULT_BACKEND=8
# stamp = control cycle time, frame_id = world.
std_msgs/Header header
# Capture time of the depth frame whose perception result this cycle used; 0 = none yet.
builtin_interfaces/Time frame_stamp
# True while the arm is stopping or held because of a fault.
bool hold
uint32 fault_bits
# Repulsive velocity applied at the end effector, world frame [m/s].
geometry_msgs/Vector3 repulsive_ee_in_world
# Tool point, world frame [m].
geometry_msgs/Point tool_in_world
# Distance of the tool point from its held (task) position [m].
float64 tool_displacement_m
# Joint velocities the control law asked for this cycle, before the trajectory stage [rad/s].
float64[7] desired_velocity
