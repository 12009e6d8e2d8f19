# A topological map: the set of states S (paper eq. 1) and the transition probabilities between
# them (the "bindings" of Figure 1). No metric information.
std_msgs/Header header      # stamp: time of the newest observation used in the estimate; frame_id: unused ("")

string[] feature_names      # the M features, in the order of every mean and covariance below
string[] feature_units      # the unit of each feature, same order
TopoState[] states          # the N states
float64[] transitions       # A, N x N row-major in state order: A[i*N+j] = P(s_t = states[j] | s_{t-1} = states[i]) [1], rows sum to 1
float64[] transition_counts # xi, N x N row-major in state order: soft count of stored consecutive observation pairs (i, j), sum_t w_{t-1,i} w_{t,j}, the prior left out [transitions]; empty when unknown (a map file of format version 1). The graph's edges come from it (core::graphEdges)
LineageEntry[] lineage      # which ids of the previous map became which of this one at the re-fit that made it; empty when it kept every id, for the first map and for a loaded map

# How this estimate was obtained
uint32 observations_used    # number t of observations in the store at the last fit
uint32 em_iterations        # EM iterations of the last stabilisation
float64 log_likelihood      # L(S) of eq. (4) over the store [nats]
float64 delta               # stopping quantity delta of eq. (12) at the last iteration [1]
bool converged              # true: delta < Delta_delta; false: stopped at the iteration cap
float64 autocorrelation_time    # tau: integrated autocorrelation time of the residuals the number of states was chosen with (mapper ~sample_size) [observations], >= 1; 1 = every observation counted independent
float64 effective_observations  # observations_used / autocorrelation_time: the independent observations the store is worth [observations]
string entropy_mode         # which reading of eq. (13) gave each state's entropy: "paper" or "normalized"
string covariance_type      # structure of the states' covariances: "full" (each state its own), "diagonal" (each its own, off-diagonal entries 0), "tied" (one matrix shared by every state) or "tied_diagonal"; every state's covariance is sent in full whatever the type
