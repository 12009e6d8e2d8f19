# The PAPER PRESET (launch/config/paper/): the configuration of Vale & Ribeiro's experiment, as
# topo_em shipped it before issue 15: the paper's 4-vector (laser and sonar free-area mean and
# variance), every observation counted as independent with penalty_factor 20, full covariances.
# It gives 3 states for 10 of 10 paper-world seeds (scripts/evaluate_paper_world.sh, which runs
# it by default); the demo (demo.launch, scripts/demo.sh, demo.test) runs it. The shipped files
# for any building are launch/config/*.yaml. Load it with pipeline.launch
# config_dir:=$(find topo_em)/launch/config/paper, or offline --features-params/--mapper-params/
# --localizer-params on these files.
# topo_em/localizer nodelet: private parameters, each set to its built-in default.
default_self_transition: 0.9   # P(stay) used when the map has no transitions [1]
transition_floor: 0.0001       # mixed into every transition row so any state can be reached [1]
new_state_prior: 0.01          # belief a state gets when it appears in the map [1]
max_log_emission_ratio: 50.0   # one observation changes a belief ratio by at most e^this [nats]
initial_belief_from_weights: true  # initial belief = state weights c_j (else uniform)
map_file: ""                   # non-empty: localisation-only mode on this saved map (the topo_map topic is ignored)
queue_size: 100                # Observation subscriber queue
