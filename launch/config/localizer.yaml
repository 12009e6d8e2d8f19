# topo_em/localizer nodelet: private parameters, each set to its built-in default.
# (test_shipped_defaults fails when a value here and the code's default disagree.)
default_self_transition: 0.9   # P(stay) used when the map has no transitions [1]
transition_floor: 0.0001       # mixed into every transition row so any state can be reached [1]
new_state_prior: 0.01          # belief a state gets when it appears in the map [1]
max_log_emission_ratio: 50.0   # one observation changes a belief ratio by at most e^this [nats]
initial_belief_from_weights: true  # initial belief = state weights c_j (else uniform)
map_file: ""                   # non-empty: localisation-only mode on this saved map (the topo_map topic is ignored)
publish_map: false             # with map_file: publish that map on topo_map (latched) for rviz; only where no mapper
                               # publishes there (pipeline.launch sets it when map_file is given and mapper:=false)
queue_size: 100                # Observation subscriber queue
