format: topo_em_map
version: 1
feature_names: []
feature_units: []
entropy_mode: normalized
stamp: 1.7976931348623157e308
report: {observations_used: 18446744073709551615, em_iterations: 2147483647, log_likelihood: -1, delta: 1, converged: yes}
states: []
transitions: []
