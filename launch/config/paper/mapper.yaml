# The PAPER PRESET (launch/config/paper/): the configuration of Vale & Ribeiro's experiment, as
# topo_em shipped it before issue 15: the paper's 4-vector (laser and sonar free-area mean and
# variance), every observation counted as independent with penalty_factor 20, full covariances.
# It gives 3 states for 10 of 10 paper-world seeds (scripts/evaluate_paper_world.sh, which runs
# it by default); the demo (demo.launch, scripts/demo.sh, demo.test) runs it. The shipped files
# for any building are launch/config/*.yaml. Load it with pipeline.launch
# config_dir:=$(find topo_em)/launch/config/paper, or offline --features-params/--mapper-params/
# --localizer-params on these files.
# topo_em/mapper nodelet: private parameters, each set to its built-in default but two
# (penalty_factor and sample_size, explained below: the paper's "low accuracy").
# test_offline_pipeline checks them.

# --- dynamic EM (paper sections 3.1-3.3) ---
initial_states: 1            # N0, states of the first fit [states]
max_states: 32               # hard cap on N [states]
entropy_mode: normalized     # reading of eq. (13): normalized (entropy of q_ij = w_ij / sum_i w_ij) or paper (sum_i w_ij log w_ij)
entropy_threshold: 2.995732273553991  # H_min [nats]; normalized: log(20), remove a state representing < 20 observations (dynamic_reconfigure)
new_state_init: poorly_represented    # section 3.3: combination | uniform | poorly_represented
# Not the code's default (1, with sample_size effective below):
# consecutive observations are 2 s windows at 10 Hz and share ~20 samples; their measured
# autocorrelation time is 15-80 observations, so BIC over-counts the evidence for a split by
# about that much. 20 = window x rate. Use window [s] x observation rate [Hz] for your robot.
penalty_factor: 20.0         # multiplies BIC's p log t when checking an added/removed state [1]; > 1 = the paper's "low accuracy"
# How many observations that check counts: effective (the code's default: t / tau, tau the
# integrated autocorrelation time of the residuals, estimated from the data at each search, so
# nothing to re-tune per rate, window or speed; use it with penalty_factor 1) or independent
# (t, plain BIC: the fixed penalty_factor above stands in for tau).
sample_size: independent     # effective | independent
oscillation_interval: 4      # trials over which N must stay put before a refit stops [trials]
oscillation_threshold: 1     # allowed |N_trial - N| in that interval [states]
max_outer_steps: 40          # stabilisations per refit at most
search_period: 10            # a warm re-fit runs the add/remove search at least every this many re-fits ... [re-fits]; 1 = every re-fit (the paper)
search_fraction: 0.1         # ... and when the observations since the last search are this fraction of the store [1]
novelty_observations: 20     # ... and at once when this many observations since the last search lie outside every state's 99.9 % region [observations]
store_capacity: 20000        # observations kept for re-estimation; the oldest is evicted first [observations]
min_observations: 10         # no fit below this many stored observations [observations]
seed: 1                      # all randomness (initialisations); same data + seed = same map
em_max_iterations: 500       # EM iteration cap per stabilisation (reported when hit)
em_stability_window: 3       # L of eq. (11) [iterations]
em_delta_threshold: 0.001    # Delta_delta of eq. (12), per stored observation [1] (dynamic_reconfigure)
# The nodelet's default, not the core EM's (0.001): a state may be no narrower than 0.2 of a
# feature's spread over the store. Places, not metres: with 0.001 the corridor of the demo
# splits into states that differ by 1 m^4 in sonar-area variance (specular misses or not);
# with 0.2 the paper's three places come out for 10 of 10 simulator seeds (README, Demo).
# Lower it (0.001-0.05) for a finer map of many similar places.
em_resolution_fraction: 0.2  # smallest state std per feature, as a fraction of the feature's spread [1]
# em_feature_resolution: []  # or per feature, in feature units (default: empty, use the fraction)
# Model size: the structure of every state's covariance over the M features, and so the
# parameter count p that BIC charges per state. full: each state its own M x M (the paper; N
# M(M+1)/2 covariance parameters); diagonal: each its own diagonal (N M); tied: one full
# covariance shared by every state (M(M+1)/2); tied_diagonal: one shared diagonal (M). With
# many features (M of 6-10) a short log cannot afford a second full-covariance state.
covariance_type: full        # full | diagonal | tied | tied_diagonal

# --- transitions (the map's bindings) ---
dirichlet_alpha: 0.01        # pseudo-count added to every soft transition count [observations]
max_gap: 5.0                 # consecutive observations further apart are not a transition [s]

# --- node ---
refit_period_observations: 50  # re-fit after this many new observations (dynamic_reconfigure)
refit_period: 0.0            # and/or after this much sensor time [s]; 0 = off (dynamic_reconfigure)
refit_growth: 0.25           # of those, run one when the observations since the last re-fit are >= this x the store [1]; 0 = every one (dynamic_reconfigure)
refit_max_interval: 60.0     # ... or when the last re-fit is this much sensor time old [s]; 0 = no bound (dynamic_reconfigure)
features: []                 # feature names to map, in order; [] = all features of the first Observation
# feature_lower: []          # override the physical bounds the observations carry [feature units]
# feature_upper: []
map_file: ""                 # default file of ~save_map / ~load_map
load_map_on_start: false     # warm-start from map_file when the first observation arrives
save_map_on_shutdown: false  # write map_file when the nodelet is unloaded
queue_size: 1000             # Observation subscriber queue
worker_policy: idle          # re-fit thread below the scan -> State path: idle (SCHED_IDLE) | normal (at worker_nice)
worker_nice: 10              # nice of the re-fit thread under worker_policy normal [-20, 19]; < 0 needs CAP_SYS_NICE
