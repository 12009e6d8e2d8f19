format: topo_em_map
version: 1
feature_names: ["laser_area_mean", "laser_area_variance"]
feature_units: ["m^2", "m^4"]
entropy_mode: "normalized"
stamp: 1234.5
report: {observations_used: 900, em_iterations: 12, log_likelihood: -1200.25, delta: 0.01, converged: true}
states:
  - {id: 0, weight: 0.25, observation_count: 225, entropy: 5.1, mean: [20.5, 3], covariance: [[4, 0.5], [0.5, 1]]}
  - {id: 3, weight: 0.75, observation_count: 675, entropy: 6.2, mean: [80, 12.5], covariance: [[9, -1e-3], [-1e-3, 2.5e-7]]}
transitions: [[0.9, 0.1], [0.05, 0.95]]
