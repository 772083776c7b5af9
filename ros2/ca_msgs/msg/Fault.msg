# A fault becoming active or clearing (SPEC section 5, step 6).
std_msgs/Header header
string kind
string message
bool active
