format: topo_em_map
version: 1
feature_names: [a]
feature_units: []
entropy_mode: paper
stamp: 0
report:
  observations_used: 0
  em_iterations: 0
  log_likelihood: 0
  delta: 0
  converged: false
states:
  - id: 7
    weight: 1
    observation_count: 1e-300
    entropy: -0.0
    mean: [5e-324]
    covariance: [[1e-300]]
transitions: []
