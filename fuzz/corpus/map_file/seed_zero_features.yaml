format: topo_em_map
version: 1
feature_names: []
feature_units: []
entropy_mode: normalized
stamp: 0
report: {observations_used: 0, em_iterations: 0, log_likelihood: 0, delta: 0, converged: false}
states:
  - {id: 0, weight: 1, observation_count: 1, entropy: 0, mean: [], covariance: []}
transitions: [[1]]
