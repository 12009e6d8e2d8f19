# Where the robot is in the topological map: output of the HMM forward filter.
std_msgs/Header header     # stamp: stamp of the Observation this belief is for; frame_id: robot base frame

time map_stamp             # header.stamp of the TopoMap this belief refers to [s]
uint32 state_id            # id of the most likely state (argmax of belief); meaningless when belief is empty
float64 probability        # belief of that state [1]
uint32[] state_ids         # ids of all states, in the map's state order
float64[] belief           # P(s_t = state_ids[k] | o_1..o_t) [1], same order, sums to 1
float64 log_likelihood     # log p(o_t | o_1..o_{t-1}, map): the observation's predictive log-density [nats]; very low = "nowhere known"
uint32 observed_features   # number of non-missing features used in this update [1]
