# One state s_j of the topological map: a Gaussian N(mu_j, R_j) over the M features (paper eq. 1).
uint32 id                 # stable id: kept by a state across re-estimation, never reused after removal
float64 weight            # mixture weight c_j (eq. 10) [1], sum over the map's states = 1
float64[] mean            # mu_j, M values, in the map's feature order [feature units]
float64[] covariance      # R_j, M x M row-major, in the map's feature order [product of the two features' units]
float64 observation_count # effective number of stored observations the state explains: sum_i w_ij [observations]
float64 entropy           # H_j, the entropy used by the state-removal rule, per the map's entropy_mode [nats]
