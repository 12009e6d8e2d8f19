# One observation o_t of the paper (section 3): a vector of M features extracted from the
# range sensors over a time window. A feature that could not be measured (sensor absent,
# stale, or no usable reading) is missing, the paper's "o_t(v_j) = empty set".
std_msgs/Header header          # stamp: sensor time of the newest reading used [s]; frame_id: robot base frame

Feature[] features               # one entry per configured feature, in a stable order
