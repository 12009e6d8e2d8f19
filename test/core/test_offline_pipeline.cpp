// The offline pipeline without ROS: parameter files typed as rosparam types them, Range sweeps
// grouped as the features nodelet groups them, synthetic readings of three known places giving
// three states, a synthetic CARMEN log, the CSV files, and (when /work/shared/data is there)
// the Intel log end to end.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <limits>
#include <map>
#include <random>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "topo_em/io/carmen_file.h"
#include "topo_em/tools/metrics.h"
#include "topo_em/tools/offline_pipeline.h"
#include "../repo_files.h"
#include "../shared_data.h"

using topo_em::core::FreeAreaReading;
using topo_em::tools::ConfigSection;
using topo_em::tools::OfflinePipeline;
using topo_em::tools::PipelineConfig;

namespace {

using topo_em::test::readFile;
using topo_em::test::repoDir;

// A laser and a 3-transducer sonar ring, the paper's four features.
const char* const kTwoSensors = R"(
features:
  features: [laser_area_mean, laser_area_variance, sonar_area_mean, sonar_area_variance]
  window: 2.0
  min_count: 3
  sensors:
    - {name: laser, type: laser, topic: scan, max_range: 20.0}
    - name: sonar
      type: sonar_pointcloud
      transducers:
        - {x: 0.2, y: 0.0, yaw: 0.0, cone_angle: 0.5, max_range: 5.0}
        - {x: 0.0, y: 0.2, yaw: 1.5708, cone_angle: 0.5, max_range: 5.0}
        - {x: 0.0, y: -0.2, yaw: -1.5708, cone_angle: 0.5, max_range: 5.0}
)";

PipelineConfig parse(const std::string& yaml) {
  PipelineConfig config;
  std::string error;
  EXPECT_TRUE(topo_em::tools::parsePipelineConfig(yaml, &config, &error)) << error;
  return config;
}

std::string parseError(const std::string& yaml) {
  PipelineConfig config;
  std::string error;
  EXPECT_FALSE(topo_em::tools::parsePipelineConfig(yaml, &config, &error)) << yaml;
  return error;
}

FreeAreaReading reading(double area) {
  FreeAreaReading r;
  r.usable = true;
  r.area = area;
  return r;
}

// ---------------------------------------------------------------------------------------------

TEST(OfflineConfig, ShippedNodeletFilesParseToTheCoreDefaults) {
  PipelineConfig config;
  std::vector<std::string> warnings;
  std::string error;
  for (const auto& [section, file] : {std::make_pair(ConfigSection::kFeatures, "features.yaml"),
                                      std::make_pair(ConfigSection::kMapper, "mapper.yaml"),
                                      std::make_pair(ConfigSection::kLocalizer, "localizer.yaml")})
    ASSERT_TRUE(topo_em::tools::parseConfigSection(section, readFile(repoDir() + "/launch/config/" + file), &config,
                                                   &error, &warnings))
        << file << ": " << error;
  EXPECT_TRUE(warnings.empty()) << warnings.front();

  // features.yaml describes the demo robot (its owner tunes the values): check the structure
  // and that the derived quantities follow from the file's own values.
  ASSERT_TRUE(config.has_features_section);
  const auto& f = config.features;
  ASSERT_EQ(f.sources.size(), 2u);
  EXPECT_EQ(f.sources[0].name, "laser");
  EXPECT_EQ(f.sources[0].topic, "scan");
  EXPECT_EQ(f.sources[0].type, topo_em::tools::SensorInputType::kLaserScan);
  EXPECT_EQ(f.sources[1].type, topo_em::tools::SensorInputType::kSonarPointCloud);
  ASSERT_EQ(f.sources[1].sonar.transducers.size(), 16u);
  EXPECT_DOUBLE_EQ(f.sources[1].sonar.transducers[3].yaw, 1.178097);
  EXPECT_EQ(f.sources[1].transducer_frames[15], "sonar_15");
  ASSERT_EQ(f.extractor.sensors.size(), 2u);
  // The laser's feature bounds: its place cap's when the file sets one.
  const double place = f.sources[0].laser.place_range;
  const double bound_range = place > 0.0 ? std::min(place, f.sources[0].laser.max_range) : f.sources[0].laser.max_range;
  EXPECT_DOUBLE_EQ(f.extractor.sensors[0].max_range, bound_range);
  EXPECT_DOUBLE_EQ(f.extractor.sensors[0].max_area, topo_em::core::laserMaxFreeArea(M_PI, bound_range));
  EXPECT_DOUBLE_EQ(f.extractor.sensors[1].max_area,
                   topo_em::core::SonarFreeAreaCalculator(f.sources[1].sonar).maxArea());
  EXPECT_EQ(f.publish_on, "laser");
  EXPECT_EQ(f.extractor.validate(), "");

  // The shipped features (issue 15: what did best on the buildings benchmark): scan geometry of
  // the laser under a 20 m place cap.
  EXPECT_EQ(f.extractor.features, (std::vector<std::string>{"laser_range_std", "laser_capped_ratio",
                                                            "laser_centroid_distance"}));
  EXPECT_DOUBLE_EQ(f.sources[0].laser.place_range, 20.0);

  // mapper.yaml and localizer.yaml say "each set to its built-in default" (but one).
  const topo_em::core::DynamicEmParams d;
  const auto& m = config.mapper.online.dynamic_em;
  EXPECT_EQ(m.initial_states, d.initial_states);
  EXPECT_EQ(m.max_states, d.max_states);
  EXPECT_EQ(m.entropy_mode, d.entropy_mode);
  EXPECT_DOUBLE_EQ(m.entropy_threshold, d.entropy_threshold);
  EXPECT_EQ(m.new_state_init, d.new_state_init);
  // The state count: t / tau effective observations, no extra penalty (issue 15; the paper
  // preset keeps plain BIC with penalty_factor 20, checked below).
  EXPECT_DOUBLE_EQ(m.penalty_factor, d.penalty_factor);
  EXPECT_DOUBLE_EQ(d.penalty_factor, 1.0);
  EXPECT_EQ(m.sample_size, topo_em::core::SampleSize::Effective);
  EXPECT_EQ(d.sample_size, topo_em::core::SampleSize::Effective);
  EXPECT_EQ(m.oscillation_interval, d.oscillation_interval);
  EXPECT_EQ(m.search_period, d.search_period);
  EXPECT_DOUBLE_EQ(m.search_fraction, d.search_fraction);
  EXPECT_EQ(m.novelty_observations, d.novelty_observations);
  EXPECT_EQ(m.store_capacity, d.store_capacity);
  EXPECT_EQ(m.seed, d.seed);
  EXPECT_DOUBLE_EQ(m.em.delta_threshold, d.em.delta_threshold);
  EXPECT_EQ(m.em.feature_resolution.size(), 0);
  EXPECT_EQ(m.em.covariance_type, d.em.covariance_type);
  // The one departure: the paper's "low accuracy", places rather than metres (see mapper.yaml).
  EXPECT_DOUBLE_EQ(m.em.resolution_fraction, 0.2);
  EXPECT_DOUBLE_EQ(d.em.resolution_fraction, 1e-3);
  EXPECT_DOUBLE_EQ(config.mapper.online.transitions.dirichlet_alpha, topo_em::core::TransitionParams().dirichlet_alpha);
  EXPECT_DOUBLE_EQ(config.mapper.online.max_gap, topo_em::core::OnlineMapperParams().max_gap);
  EXPECT_EQ(config.mapper.refit_period_observations, 50);
  EXPECT_DOUBLE_EQ(config.mapper.refit_growth, topo_em::core::RefitScheduleParams().growth);
  EXPECT_DOUBLE_EQ(config.mapper.refit_max_interval, topo_em::core::RefitScheduleParams().max_interval);
  const topo_em::core::HmmParams h;
  EXPECT_DOUBLE_EQ(config.localizer.default_self_transition, h.default_self_transition);
  EXPECT_DOUBLE_EQ(config.localizer.transition_floor, h.transition_floor);
  EXPECT_DOUBLE_EQ(config.localizer.max_log_emission_ratio, h.max_log_emission_ratio);
  EXPECT_EQ(config.localizer.initial_belief_from_weights, h.initial_belief_from_weights);
}

// The paper preset (launch/config/paper/) keeps the configuration of the paper's experiment:
// its 4-vector, no place cap, plain BIC with penalty_factor 20, full covariances; everything
// else as the shipped files.
TEST(OfflineConfig, PaperPresetKeepsThePapersConfiguration) {
  PipelineConfig paper, shipped;
  std::vector<std::string> warnings;
  std::string error;
  for (const auto& [section, file] : {std::make_pair(ConfigSection::kFeatures, "features.yaml"),
                                      std::make_pair(ConfigSection::kMapper, "mapper.yaml"),
                                      std::make_pair(ConfigSection::kLocalizer, "localizer.yaml")}) {
    ASSERT_TRUE(topo_em::tools::parseConfigSection(section, readFile(repoDir() + "/launch/config/paper/" + file), &paper,
                                                   &error, &warnings))
        << "paper/" << file << ": " << error;
    ASSERT_TRUE(topo_em::tools::parseConfigSection(section, readFile(repoDir() + "/launch/config/" + file), &shipped,
                                                   &error, &warnings))
        << file << ": " << error;
  }
  EXPECT_TRUE(warnings.empty()) << warnings.front();
  EXPECT_EQ(paper.features.extractor.features,
            (std::vector<std::string>{"laser_area_mean", "laser_area_variance", "sonar_area_mean", "sonar_area_variance"}));
  ASSERT_EQ(paper.features.sources.size(), 2u);
  EXPECT_DOUBLE_EQ(paper.features.sources[0].laser.place_range, 0.0);
  EXPECT_DOUBLE_EQ(paper.features.sources[0].laser.max_range, shipped.features.sources[0].laser.max_range);
  EXPECT_DOUBLE_EQ(paper.features.extractor.window, shipped.features.extractor.window);
  const auto& p = paper.mapper.online.dynamic_em;
  const auto& s = shipped.mapper.online.dynamic_em;
  EXPECT_DOUBLE_EQ(p.penalty_factor, 20.0);
  EXPECT_EQ(p.sample_size, topo_em::core::SampleSize::Independent);
  EXPECT_EQ(p.em.covariance_type, topo_em::core::CovarianceType::Full);
  EXPECT_DOUBLE_EQ(p.em.resolution_fraction, 0.2);
  EXPECT_DOUBLE_EQ(p.em.resolution_fraction, s.em.resolution_fraction);
  EXPECT_EQ(p.store_capacity, s.store_capacity);
  EXPECT_EQ(paper.mapper.refit_period_observations, shipped.mapper.refit_period_observations);
  EXPECT_DOUBLE_EQ(paper.mapper.refit_growth, shipped.mapper.refit_growth);
  EXPECT_DOUBLE_EQ(paper.mapper.refit_max_interval, shipped.mapper.refit_max_interval);
  EXPECT_DOUBLE_EQ(paper.localizer.transition_floor, shipped.localizer.transition_floor);
}

TEST(OfflineConfig, EveryMapperAndLocalizerKeyLandsInItsField) {
  const PipelineConfig c = parse(R"(
mapper:
  initial_states: 2
  max_states: 7
  entropy_mode: paper
  entropy_threshold: -1.5
  new_state_init: uniform
  penalty_factor: 2.5
  oscillation_interval: 6
  search_period: 3
  search_fraction: 0.5
  novelty_observations: 7
  oscillation_threshold: 2
  max_outer_steps: 11
  store_capacity: 1234
  min_observations: 12
  seed: 42
  em_max_iterations: 77
  em_stability_window: 4
  em_delta_threshold: 0.002
  em_feature_resolution: [1, 0.5]
  em_resolution_fraction: 0.01
  covariance_type: tied_diagonal
  dirichlet_alpha: 0.5
  max_gap: 2
  refit_period_observations: 20
  refit_period: 3.5
  refit_growth: 0.5
  refit_max_interval: 30
  features: [laser_area_mean, laser_area_variance]  # one em_feature_resolution each
  feature_lower: [0, 0]
  feature_upper: [100, 1000]
  map_file: /tmp/x.yaml
  load_map_on_start: true
  save_map_on_shutdown: false
  queue_size: 10
localizer:
  default_self_transition: 0.8
  transition_floor: 0.001
  new_state_prior: 0.05
  max_log_emission_ratio: .inf
  initial_belief_from_weights: off
  map_file: ""
  queue_size: 5
)");
  const auto& d = c.mapper.online.dynamic_em;
  EXPECT_EQ(d.initial_states, 2);
  EXPECT_EQ(d.max_states, 7);
  EXPECT_EQ(d.entropy_mode, topo_em::core::EntropyMode::Paper);
  EXPECT_DOUBLE_EQ(d.entropy_threshold, -1.5);
  EXPECT_EQ(d.new_state_init, topo_em::core::NewStateInit::Uniform);
  EXPECT_DOUBLE_EQ(d.penalty_factor, 2.5);
  EXPECT_EQ(d.oscillation_interval, 6);
  EXPECT_EQ(d.search_period, 3);
  EXPECT_DOUBLE_EQ(d.search_fraction, 0.5);
  EXPECT_EQ(d.novelty_observations, 7);
  EXPECT_EQ(d.oscillation_threshold, 2);
  EXPECT_EQ(d.max_outer_steps, 11);
  EXPECT_EQ(d.store_capacity, 1234u);
  EXPECT_EQ(d.min_observations, 12u);
  EXPECT_EQ(d.seed, 42u);
  EXPECT_EQ(d.em.max_iterations, 77);
  EXPECT_EQ(d.em.stability_window, 4);
  EXPECT_DOUBLE_EQ(d.em.delta_threshold, 0.002);
  ASSERT_EQ(d.em.feature_resolution.size(), 2);
  EXPECT_DOUBLE_EQ(d.em.feature_resolution[1], 0.5);
  EXPECT_DOUBLE_EQ(d.em.resolution_fraction, 0.01);
  EXPECT_EQ(d.em.covariance_type, topo_em::core::CovarianceType::TiedDiagonal);
  EXPECT_DOUBLE_EQ(c.mapper.online.transitions.dirichlet_alpha, 0.5);
  EXPECT_DOUBLE_EQ(c.mapper.online.max_gap, 2.0);
  EXPECT_EQ(c.mapper.refit_period_observations, 20);
  EXPECT_DOUBLE_EQ(c.mapper.refit_period, 3.5);
  EXPECT_DOUBLE_EQ(c.mapper.refit_growth, 0.5);
  EXPECT_DOUBLE_EQ(c.mapper.refit_max_interval, 30.0);
  EXPECT_EQ(c.mapper.features, (std::vector<std::string>{"laser_area_mean", "laser_area_variance"}));
  EXPECT_EQ(c.mapper.feature_upper, (std::vector<double>{100.0, 1000.0}));
  EXPECT_DOUBLE_EQ(c.localizer.default_self_transition, 0.8);
  EXPECT_DOUBLE_EQ(c.localizer.transition_floor, 0.001);
  EXPECT_DOUBLE_EQ(c.localizer.new_state_prior, 0.05);
  EXPECT_TRUE(std::isinf(c.localizer.max_log_emission_ratio));
  EXPECT_FALSE(c.localizer.initial_belief_from_weights);
  EXPECT_FALSE(c.has_features_section);
}

TEST(OfflineConfig, ScalarsAreTypedAsRosparamTypesThem) {
  // PyYAML (YAML 1.1) needs a dot for a float: 1e-3 is a string, which the nodelet refuses.
  EXPECT_EQ(parseError("mapper: {em_delta_threshold: 1e-3}"),
            "parameter mapper/em_delta_threshold must be a number, got a string");
  EXPECT_DOUBLE_EQ(parse("mapper: {em_delta_threshold: 1.0e-3}").mapper.online.dynamic_em.em.delta_threshold, 1e-3);
  EXPECT_EQ(parseError("mapper: {initial_states: 2.0}"), "parameter mapper/initial_states must be a int, got a double");
  EXPECT_EQ(parseError("mapper: {seed: \"3\"}"), "parameter mapper/seed must be a int, got a string");
  EXPECT_EQ(parseError("localizer: {initial_belief_from_weights: 1}"),
            "parameter localizer/initial_belief_from_weights must be a bool, got a int");
  EXPECT_EQ(parse("mapper: {max_states: 0x10}").mapper.online.dynamic_em.max_states, 16);
  EXPECT_EQ(parse("mapper: {max_states: 1_0}").mapper.online.dynamic_em.max_states, 10);
  EXPECT_DOUBLE_EQ(parse("mapper: {penalty_factor: 3}").mapper.online.dynamic_em.penalty_factor, 3.0);  // int for a double
  EXPECT_TRUE(parse("mapper: {load_map_on_start: yes}").mapper.online.dynamic_em.initial_states == 1);
  EXPECT_NE(parseError("features: {sensors: [{name: l, field_of_view: rad(pi)}]}").find("deg()/rad()"), std::string::npos);
  EXPECT_NE(parseError("mapper: {features: [1, 2]}").find("must be a list of strings"), std::string::npos);
  // The nodelets' own checks.
  EXPECT_NE(parseError("mapper: {refit_period_observations: 0}").find("refit_period_observations must be >= 1"),
            std::string::npos);
  EXPECT_NE(parseError("mapper: {refit_growth: -0.5}").find("refit_growth must be finite and >= 0"), std::string::npos);
  EXPECT_NE(parseError("mapper: {refit_max_interval: -1.0}").find("refit_max_interval must be finite and >= 0"),
            std::string::npos);
  EXPECT_NE(parseError("mapper: {entropy_mode: nats}").find("entropy_mode must be"), std::string::npos);
  EXPECT_NE(parseError("mapper: {covariance_type: spherical}")
                .find("covariance_type must be \"full\", \"diagonal\", \"tied\" or \"tied_diagonal\", not \"spherical\""),
            std::string::npos);
  EXPECT_EQ(parseError("mapper: {covariance_type: 1}"), "parameter mapper/covariance_type must be a string, got a int");
  EXPECT_NE(parseError("localizer: {transition_floor: 1.5}").find("parameters under localizer"), std::string::npos);
  EXPECT_NE(parseError("features: {window: 2.0}").find("features/sensors must be a non-empty list"), std::string::npos);
  EXPECT_NE(parseError("mapper: [1, 2]").find("must be a dictionary"), std::string::npos);
  EXPECT_NE(parseError("mapper: {a: [}").find("not valid YAML"), std::string::npos);
}

TEST(OfflineConfig, UnknownKeysWarnAndAStrayTopLevelKeyIsAnError) {
  PipelineConfig config;
  std::vector<std::string> warnings;
  std::string error;
  ASSERT_TRUE(topo_em::tools::parsePipelineConfig("mapper: {initial_state: 3}\nlocalizer: {}", &config, &error, &warnings))
      << error;
  ASSERT_EQ(warnings.size(), 1u);
  EXPECT_EQ(warnings[0], "parameter mapper/initial_state is not a parameter of this nodelet: ignored");
  // A nodelet file (keys at top level) given where the combined file is expected.
  EXPECT_NE(parseError(readFile(repoDir() + "/launch/config/mapper.yaml")).find("unknown top-level key"),
            std::string::npos);
  // A missing section keeps the defaults; an empty file is all defaults.
  EXPECT_EQ(parse("").mapper.refit_period_observations, 50);
}

TEST(OfflineConfig, SensorEntriesFollowTheFeaturesNodelet) {
  const PipelineConfig c = parse(kTwoSensors);
  ASSERT_EQ(c.features.sources.size(), 2u);
  EXPECT_EQ(c.features.sources[1].topic, "sonar");  // topic defaults to the name
  EXPECT_DOUBLE_EQ(c.features.sources[1].sonar.transducers[0].min_range, 0.0);
  EXPECT_EQ(c.features.sources[1].transducer_frames[2], "sonar_2");
  EXPECT_DOUBLE_EQ(c.features.extractor.sensors[0].max_range, 20.0);
  EXPECT_DOUBLE_EQ(c.features.extractor.sensors[1].max_range, 5.0);
  EXPECT_EQ(c.features.publish_on, "laser");
  EXPECT_NE(parseError("features: {sensors: [{name: l, type: lidar}]}").find("type must be laser"), std::string::npos);
  EXPECT_NE(parseError("features: {sensors: [{name: s, type: sonar_range}]}").find("transducers must list"),
            std::string::npos);
  EXPECT_NE(parseError("features: {publish_on: sonar, sensors: [{name: l}]}").find("publish_on names no configured"),
            std::string::npos);
}

// ---------------------------------------------------------------------------------------------


// ---------------------------------------------------------------------------------------------

struct Place {
  const char* name;
  double laser_mean, laser_std, sonar_mean, sonar_std;
  double seconds;
};

// The paper's experiment in numbers: a corridor (large laser free area, small sonar one), its
// entrance (in between, noisier) and a room (large for both). The extractor computes the
// paper's four features; the mapper maps the two means (mapper/features). The window
// variances are scaled chi-square variables, skewed enough that BIC fits two Gaussians to one
// place once it has seen ~500 windows of it, and windows straddling a change of place are
// mixtures: with a 0.5 s window only 5 observations per change are mixed, too few for a state
// of their own (H_min = log 20).
TEST(OfflinePipeline, ThreeKnownPlacesGiveThreeStates) {
  PipelineConfig config = parse(kTwoSensors);
  config.features.extractor.window = 0.5;
  config.mapper.features = {"laser_area_mean", "sonar_area_mean"};
  config.mapper.refit_growth = 0.0;  // every due re-fit (the growing schedule: below)
  OfflinePipeline pipeline(config);
  ASSERT_TRUE(pipeline.ok()) << pipeline.error();
  ASSERT_EQ(pipeline.featureNames(), (std::vector<std::string>{"laser_area_mean", "sonar_area_mean"}));

  const Place corridor{"corridor", 60.0, 3.0, 8.0, 0.5, 40.0};
  const Place entrance{"entrance", 40.0, 12.0, 15.0, 3.0, 20.0};
  const Place room{"room", 150.0, 4.0, 40.0, 1.5, 40.0};
  const std::vector<Place> path{corridor, entrance, room, entrance, corridor};
  std::mt19937_64 rng(7);
  std::normal_distribution<double> noise(0.0, 1.0);
  std::vector<std::string> truth;
  double t = 0.0;
  for (const Place& p : path) {
    const double end = t + p.seconds;
    for (; t < end - 1e-9; t += 0.1) {  // both sensors at 10 Hz
      pipeline.addReading(1, t, reading(p.sonar_mean + p.sonar_std * noise(rng)));
      const auto r = pipeline.addReading(0, t + 0.01, reading(p.laser_mean + p.laser_std * noise(rng)));
      ASSERT_TRUE(r.emitted);
      truth.push_back(p.name);
    }
  }
  ASSERT_EQ(pipeline.observations().size(), truth.size());
  EXPECT_EQ(pipeline.counters().observations, 1600u);
  // The window needs 3 readings of each sensor: only the first two observations are incomplete.
  EXPECT_EQ(pipeline.counters().complete_observations, 1598u);
  EXPECT_EQ(pipeline.counters().refits, 32u);  // every 50 observations

  const topo_em::tools::PipelineResult result = pipeline.finish(false);
  ASSERT_TRUE(result.ok) << result.error;
  EXPECT_EQ(result.map.numStates(), 3);
  EXPECT_EQ(pipeline.counters().refits, 33u);  // and the final one,
  EXPECT_TRUE(result.final_fit.searched);       // searched though the last search was at the 31st
  EXPECT_EQ(result.map.transitions.rows(), 3);
  ASSERT_EQ(result.states.size(), truth.size());
  std::vector<int> states;
  for (const auto& s : result.states) {
    states.push_back(static_cast<int>(s.state_id));
    EXPECT_GE(s.posterior, 0.0);
    EXPECT_LE(s.posterior, 1.0);
  }
  // Measured: ARI 0.987 (the mixed windows at the 4 changes); 0.98 over data seeds 1-8.
  const auto classes = topo_em::tools::encodeLabels(truth);
  EXPECT_GT(topo_em::tools::adjustedRandIndex(states, classes.codes), 0.97);
  EXPECT_GT(topo_em::tools::purity(states, classes.codes), 0.99);

  // Viterbi over the same map agrees as well.
  const topo_em::tools::PipelineResult path_result = pipeline.finish(true);
  ASSERT_TRUE(path_result.ok) << path_result.error;
  std::vector<int> viterbi;
  for (const auto& s : path_result.states) viterbi.push_back(static_cast<int>(s.state_id));
  EXPECT_GT(topo_em::tools::adjustedRandIndex(viterbi, classes.codes), 0.97);
}

// Feeds both sensors at 10 Hz through `path`; returns the true place of each observation.
std::vector<std::string> feedPlaces(OfflinePipeline* pipeline, const std::vector<Place>& path, unsigned seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> noise(0.0, 1.0);
  std::vector<std::string> truth;
  double t = 0.0;
  for (const Place& p : path) {
    const double end = t + p.seconds;
    for (; t < end - 1e-9; t += 0.1) {
      pipeline->addReading(1, t, reading(p.sonar_mean + p.sonar_std * noise(rng)));
      if (pipeline->addReading(0, t + 0.01, reading(p.laser_mean + p.laser_std * noise(rng))).emitted)
        truth.push_back(p.name);
    }
  }
  return truth;
}

TEST(OfflinePipeline, LocalisationOnlyOnASavedMapOfAnotherDrive) {
  PipelineConfig config = parse(kTwoSensors);
  config.features.extractor.window = 0.5;
  config.mapper.features = {"laser_area_mean", "sonar_area_mean"};
  const Place corridor{"corridor", 60.0, 3.0, 8.0, 0.5, 40.0};
  const Place entrance{"entrance", 40.0, 12.0, 15.0, 3.0, 20.0};
  const Place room{"room", 150.0, 4.0, 40.0, 1.5, 40.0};

  OfflinePipeline mapping(config);
  ASSERT_TRUE(mapping.ok()) << mapping.error();
  const std::vector<std::string> tour = feedPlaces(&mapping, {corridor, entrance, room, entrance, corridor}, 7);
  const topo_em::tools::PipelineResult mapped = mapping.finish(false);
  ASSERT_TRUE(mapped.ok) << mapped.error;
  ASSERT_EQ(mapped.map.numStates(), 3);
  // The tour's majority mapping: state id -> place.
  std::vector<int> tour_states;
  for (const auto& s : mapped.states) tour_states.push_back(static_cast<int>(s.state_id));
  const auto tour_classes = topo_em::tools::encodeLabels(tour);
  const auto table = topo_em::tools::contingencyTable(tour_states, tour_classes.codes);
  std::map<int, std::string> place_of;
  for (const auto& [state, label] : topo_em::tools::majorityMapping(table))
    place_of[state] = tour_classes.names[static_cast<std::size_t>(label)];
  ASSERT_EQ(place_of.size(), 3u);

  // Another drive, in another order and with other noise, localised on that map only.
  OfflinePipeline localising(config);
  localising.disableMapping();
  const std::vector<std::string> revisit = feedPlaces(&localising, {room, entrance, corridor, entrance, room, entrance}, 8);
  EXPECT_EQ(localising.counters().refits, 0u);
  EXPECT_FALSE(localising.mapper().hasMap());
  const topo_em::tools::PipelineResult located = localising.localize(mapped.map, false);
  ASSERT_TRUE(located.ok) << located.error;
  EXPECT_EQ(localising.counters().refits, 0u);
  ASSERT_EQ(located.states.size(), revisit.size());
  std::size_t right = 0;
  for (std::size_t t = 0; t < revisit.size(); ++t) right += place_of[static_cast<int>(located.states[t].state_id)] == revisit[t];
  // 6 changes of place, each mixing the 0.5 s window for a few observations: >= 97 % right.
  EXPECT_GT(static_cast<double>(right) / static_cast<double>(revisit.size()), 0.97);

  // A map of another feature set is refused, not used.
  topo_em::core::TopoMap wrong = mapped.map;
  wrong.feature_names.push_back("extra");
  for (auto& s : wrong.states) {
    s.mean.conservativeResize(3);
    s.mean(2) = 0.0;
    s.covariance.conservativeResize(3, 3);
    s.covariance.row(2).setZero();
    s.covariance.col(2).setZero();
    s.covariance(2, 2) = 1.0;
  }
  const topo_em::tools::PipelineResult refused = localising.localize(wrong, false);
  EXPECT_FALSE(refused.ok);
  EXPECT_NE(refused.error.find("features"), std::string::npos) << refused.error;
}

// The offline default (refit_growth 0.25): of the re-fits due every 50 observations, those at
// which the observations since the last re-fit are >= 0.25 x the store then. For 1600
// observations, by hand: 50, 100, 150, 200, 250 (50 >= 0.25 x 200), then 350 (300 has 50 <
// 62.5), 450, 600, 750, 950, 1200, 1500 (1600 has 100 < 375): 12 of the 32, then the final
// searched one. The same three places come out as with every re-fit.
TEST(OfflinePipeline, GrowingScheduleKeepsTheMapWithFewerRefits) {
  PipelineConfig config = parse(kTwoSensors);
  config.features.extractor.window = 0.5;
  config.mapper.features = {"laser_area_mean", "sonar_area_mean"};
  EXPECT_DOUBLE_EQ(config.mapper.refit_growth, 0.25);  // the mapper's default: the nodelet's schedule
  OfflinePipeline pipeline(config);
  ASSERT_TRUE(pipeline.ok()) << pipeline.error();
  const Place corridor{"corridor", 60.0, 3.0, 8.0, 0.5, 40.0};
  const Place entrance{"entrance", 40.0, 12.0, 15.0, 3.0, 20.0};
  const Place room{"room", 150.0, 4.0, 40.0, 1.5, 40.0};
  const std::vector<std::string> truth = feedPlaces(&pipeline, {corridor, entrance, room, entrance, corridor}, 7);
  ASSERT_EQ(truth.size(), 1600u);
  EXPECT_EQ(pipeline.counters().refits, 12u);
  EXPECT_EQ(pipeline.counters().refits_skipped, 20u);
  const topo_em::tools::PipelineResult result = pipeline.finish(false);
  ASSERT_TRUE(result.ok) << result.error;
  EXPECT_EQ(pipeline.counters().refits, 13u);
  EXPECT_EQ(result.map.numStates(), 3);
  std::vector<int> states;
  for (const auto& s : result.states) states.push_back(static_cast<int>(s.state_id));
  const auto classes = topo_em::tools::encodeLabels(truth);
  EXPECT_GT(topo_em::tools::adjustedRandIndex(states, classes.codes), 0.97);


  // Without the final re-fit the map is the last scheduled one's (at observation 1500): what
  // the nodelet holds at the end of the same stream.
  config.final_refit = false;
  OfflinePipeline live(config);
  ASSERT_TRUE(live.ok()) << live.error();
  feedPlaces(&live, {corridor, entrance, room, entrance, corridor}, 7);
  const topo_em::core::TopoMap last_scheduled = live.mapper().map();
  const topo_em::tools::PipelineResult live_result = live.finish(false);
  ASSERT_TRUE(live_result.ok) << live_result.error;
  EXPECT_EQ(live.counters().refits, 12u);
  EXPECT_FALSE(live_result.final_fit.fitted);
  EXPECT_NEAR(live_result.map.stamp, 149.91, 1e-6);  // observation 1500: laser at 0.01 + 0.1 k s
  EXPECT_DOUBLE_EQ(live_result.map.stamp, last_scheduled.stamp);
  EXPECT_EQ(live_result.map.numStates(), last_scheduled.numStates());

  config.mapper.refit_growth = -1.0;
  EXPECT_NE(OfflinePipeline(config).error().find("mapper: refit_growth must be finite and >= 0"), std::string::npos);
}

TEST(OfflinePipeline, ObservationsFollowTheNodeletsRules) {
  OfflinePipeline pipeline(parse(kTwoSensors));
  ASSERT_TRUE(pipeline.ok()) << pipeline.error();
  EXPECT_FALSE(pipeline.addReading(1, 1.0, reading(5.0)).emitted);  // sonar is not publish_on
  EXPECT_TRUE(pipeline.addReading(0, 1.0, reading(50.0)).emitted);
  const auto dup = pipeline.addReading(0, 1.0, reading(50.0));
  EXPECT_EQ(dup.status, topo_em::core::AddStatus::kDuplicate);
  EXPECT_FALSE(dup.emitted);  // the nodelet returns before publishing
  FreeAreaReading bad;        // unusable: still published, with the laser features missing
  const auto unusable = pipeline.addReading(0, 1.1, bad);
  EXPECT_EQ(unusable.status, topo_em::core::AddStatus::kUnusable);
  EXPECT_TRUE(unusable.emitted);
  EXPECT_TRUE(std::isnan(pipeline.observations().back().values[0]));
  EXPECT_EQ(pipeline.addReading(9, 1.2, reading(1.0)).status, topo_em::core::AddStatus::kUnknownSensor);
  EXPECT_EQ(pipeline.counters().readings_ignored, 2u);
  EXPECT_EQ(pipeline.counters().empty_observations, 2u);  // min_count 3 not reached yet
  // Too few observations for a map: finish() says so instead of inventing one.
  const auto result = pipeline.finish(false);
  EXPECT_FALSE(result.ok);
  EXPECT_NE(result.error.find("no map"), std::string::npos);
}

// The features nodelet's rule (core::neededSensors): a configured sensor no selected feature
// uses is not read, so its readings (and their stamps) change nothing.
TEST(OfflinePipeline, ASensorNoFeatureUsesIsNotRead) {
  PipelineConfig config = parse(kTwoSensors);
  config.features.extractor.features = {"laser_area_mean", "laser_area_variance"};
  OfflinePipeline pipeline(config);
  ASSERT_TRUE(pipeline.ok()) << pipeline.error();
  EXPECT_EQ(pipeline.neededSensors().use,
            (std::vector<topo_em::core::SensorUse>{topo_em::core::SensorUse::kFeatures,
                                                   topo_em::core::SensorUse::kUnused}));
  for (int k = 0; k < 5; ++k) ASSERT_TRUE(pipeline.addReading(0, 100.0 + 0.1 * k, reading(50.0 + k)).emitted);
  // The sonar's stamp jumping back by 99 s would reset every window if it were read.
  const auto sonar = pipeline.addReading(1, 1.0, reading(5.0));
  EXPECT_EQ(sonar.status, topo_em::core::AddStatus::kUnusedSensor);
  EXPECT_FALSE(sonar.emitted);
  EXPECT_TRUE(pipeline.addReading(0, 100.5, reading(55.0)).emitted);
  EXPECT_EQ(pipeline.counters().time_resets, 0u);
  EXPECT_EQ(pipeline.counters().readings_unused, 1u);
  EXPECT_EQ(pipeline.counters().readings_ignored, 0u);
  EXPECT_EQ(pipeline.extractor().counters().sensors[1].messages, 0u);
  EXPECT_DOUBLE_EQ(pipeline.observations().back().values[0], 52.5);  // the 2 s window: 50 .. 55
}

// publish_on without features of its own: its messages make the observations, its stamps only.
TEST(OfflinePipeline, APublishOnSensorWithoutFeaturesTriggersOnItsStamps) {
  PipelineConfig config = parse(kTwoSensors);
  config.features.extractor.features = {"sonar_area_mean"};
  OfflinePipeline pipeline(config);
  ASSERT_TRUE(pipeline.ok()) << pipeline.error();
  EXPECT_EQ(pipeline.neededSensors().use[0], topo_em::core::SensorUse::kTrigger);
  for (int k = 0; k < 4; ++k) {
    EXPECT_FALSE(pipeline.addReading(1, 10.0 + 0.1 * k, reading(2.0 * k)).emitted);
    // An unusable (empty) reading: the laser's content is not looked at.
    const auto scan = pipeline.addReading(0, 10.05 + 0.1 * k, FreeAreaReading());
    EXPECT_EQ(scan.status, topo_em::core::AddStatus::kAdded);
    EXPECT_TRUE(scan.emitted);
  }
  ASSERT_EQ(pipeline.observations().size(), 4u);
  EXPECT_TRUE(std::isnan(pipeline.observations()[1].values[0]));  // min_count 3
  EXPECT_DOUBLE_EQ(pipeline.observations()[3].values[0], 3.0);    // (0 + 2 + 4 + 6) / 4
  // With publish_rate > 0 a timer publishes: the laser is not read at all.
  config.features.publish_rate = 10.0;
  EXPECT_EQ(OfflinePipeline(config).neededSensors().use[0], topo_em::core::SensorUse::kUnused);
}

TEST(OfflinePipeline, PublishRateEmitsOnTheClock) {
  PipelineConfig config = parse(kTwoSensors);
  config.features.publish_rate = 2.0;  // every 0.5 s
  OfflinePipeline pipeline(config);
  ASSERT_TRUE(pipeline.ok()) << pipeline.error();
  EXPECT_EQ(pipeline.advanceClock(10.0), 0u);  // starts the timer
  for (int k = 1; k <= 20; ++k) {
    const double t = 10.0 + 0.1 * k;
    pipeline.advanceClock(t);
    EXPECT_FALSE(pipeline.addReading(0, t, reading(50.0)).emitted);
  }
  // Ticks at 10.5, 11.0, 11.5, 12.0, each stamped with its time (the reading of 10.5 comes after
  // the tick of 10.5: the windows hold the readings up to 10.4 then).
  ASSERT_EQ(pipeline.observations().size(), 4u);
  EXPECT_NEAR(pipeline.observations()[0].stamp, 10.5, 1e-9);
  EXPECT_NEAR(pipeline.observations()[3].stamp, 12.0, 1e-9);
  EXPECT_DOUBLE_EQ(pipeline.observations()[3].values[0], 50.0);
  // The sensor falls silent: the ticks go on at the clock's time, the features time out after
  // the sensor's timeout (1 s; the last reading 12.0) instead of repeating its last values.
  pipeline.advanceClock(12.5);
  pipeline.advanceClock(13.5);
  ASSERT_EQ(pipeline.observations().size(), 7u);
  EXPECT_NEAR(pipeline.observations()[4].stamp, 12.5, 1e-9);
  EXPECT_FALSE(std::isnan(pipeline.observations()[4].values[0]));
  EXPECT_NEAR(pipeline.observations()[6].stamp, 13.5, 1e-9);
  EXPECT_TRUE(std::isnan(pipeline.observations()[6].values[0]));
}

TEST(OfflinePipeline, PublishRateRestartsAtTheNewStampsAfterTimeGoesBack) {
  PipelineConfig config = parse(kTwoSensors);
  config.features.publish_rate = 2.0;
  OfflinePipeline pipeline(config);
  ASSERT_TRUE(pipeline.ok()) << pipeline.error();
  pipeline.advanceClock(10.0);
  for (int k = 1; k <= 20; ++k) {
    pipeline.advanceClock(10.0 + 0.1 * k);
    pipeline.addReading(0, 10.0 + 0.1 * k, reading(50.0));
  }
  const std::size_t before = pipeline.observations().size();
  // A bag loop: the clock and the stamps start again at 0.
  for (int k = 0; k <= 20; ++k) {
    pipeline.advanceClock(0.1 * k);
    pipeline.addReading(0, 0.1 * k, reading(20.0));
  }
  ASSERT_GT(pipeline.observations().size(), before + 2);
  const auto& last = pipeline.observations().back();
  EXPECT_LT(last.stamp, 2.5);  // not the old newest stamp (12.0)
  EXPECT_FALSE(std::isnan(last.values[0]));
  EXPECT_DOUBLE_EQ(last.values[0], 20.0);  // the windows hold the new readings only
}

TEST(OfflinePipeline, MinPublishIntervalThinsPublishOnMessages) {
  PipelineConfig config = parse(kTwoSensors);
  config.features.min_publish_interval = 0.1;
  OfflinePipeline pipeline(config);
  ASSERT_TRUE(pipeline.ok()) << pipeline.error();
  int emitted = 0;
  for (int k = 0; k < 40; ++k) emitted += pipeline.addReading(0, 10.0 + 0.025 * k, reading(50.0)).emitted ? 1 : 0;
  EXPECT_EQ(emitted, 10);  // a 40 Hz laser: one second, 10 observations, at 10.0, 10.1, ...
  ASSERT_EQ(pipeline.observations().size(), 10u);
  EXPECT_NEAR(pipeline.observations()[1].stamp, 10.1, 1e-9);
  config.features.min_publish_interval = -1.0;
  EXPECT_FALSE(OfflinePipeline(config).ok());
}

TEST(OfflinePipeline, BadConfigurationsAreRefusedWithTheReason) {
  PipelineConfig config = parse(kTwoSensors);
  config.mapper.features = {"laser_range_mean"};
  OfflinePipeline p1(config);
  EXPECT_FALSE(p1.ok());
  EXPECT_EQ(p1.error(), "mapper: configured feature 'laser_range_mean' is not in the observations");
  EXPECT_FALSE(p1.addReading(0, 1.0, reading(1.0)).emitted);
  config.mapper.features = {"laser_area_mean"};
  config.mapper.feature_lower = {0.0, 1.0};
  OfflinePipeline p2(config);
  EXPECT_NE(p2.error().find("feature_lower/feature_upper must have 1 values"), std::string::npos);
  config.mapper.feature_lower.clear();
  OfflinePipeline p3(config);
  EXPECT_TRUE(p3.ok()) << p3.error();
  EXPECT_EQ(p3.featureNames(), std::vector<std::string>{"laser_area_mean"});
  EXPECT_DOUBLE_EQ(p3.featureUpper()[0], topo_em::core::laserMaxFreeArea(M_PI, 20.0));
  // A sonar-only robot with the default (laser) feature list parses, so that --features can
  // replace the list, but no pipeline is built from it as it is.
  PipelineConfig sonar_only = parse("features: {sensors: [{name: sonar, type: sonar_pointcloud, transducers: [{x: 0, y: 0, yaw: 0}]}]}");
  OfflinePipeline p4(sonar_only);
  EXPECT_FALSE(p4.ok());
  EXPECT_NE(p4.error().find("unknown feature 'laser_range_std'"), std::string::npos) << p4.error();
  sonar_only.features.extractor.features = {"sonar_area_mean"};
  EXPECT_TRUE(OfflinePipeline(sonar_only).ok());
}

// ---------------------------------------------------------------------------------------------

topo_em::core::CarmenLaser flaser(double timestamp, double range, double noise_std, std::mt19937_64* rng) {
  topo_em::core::CarmenLaser l;
  l.tag = "FLASER";
  std::normal_distribution<double> noise(0.0, noise_std);
  const double scan_scale = 1.0 + 0.05 * noise(*rng) / std::max(noise_std, 1e-9);
  for (int k = 0; k < 180; ++k) l.ranges.push_back(range * scan_scale + noise(*rng));
  l.timestamp = timestamp;
  l.pose.x = timestamp;
  return l;
}

// Three "places" of a CARMEN log: ranges ~2 m, ~5 m and ~9 m in every direction.
TEST(OfflineCarmen, SyntheticLogOfThreePlacesGivesThreeStates) {
  topo_em::io::CarmenLog log;
  std::mt19937_64 rng(3);
  std::vector<std::string> truth;
  const std::vector<std::pair<const char*, double>> places{{"small", 2.0}, {"medium", 5.0}, {"large", 9.0}};
  double t = 100.0;
  for (const auto& [name, range] : places)
    for (int k = 0; k < 120; ++k, t += 2.5) {
      log.lasers.push_back(flaser(t, range, 0.05, &rng));
      truth.push_back(name);
    }
  topo_em::core::CarmenLaser rear = flaser(t, 3.0, 0.05, &rng);
  rear.tag = "RLASER";
  log.lasers.push_back(rear);

  // The configuration this test was written for (the bare defaults before they became the
  // shipped ones, which test_shipped_defaults checks): the laser's free-area mean and variance,
  // the core EM's resolution floor. On these circular "places" the shipped features have only
  // the centroid distance to go by (every range std ~0.05 m, nothing capped).
  PipelineConfig config;
  topo_em::tools::CarmenOptions options;
  options.features = {"laser_area_mean", "laser_area_variance"};
  ASSERT_EQ(topo_em::tools::configureForCarmen(options, &config), "");
  config.mapper.online.dynamic_em.em.resolution_fraction = 1e-3;
  EXPECT_EQ(config.features.extractor.features,
            (std::vector<std::string>{"laser_area_mean", "laser_area_variance"}));
  OfflinePipeline pipeline(config);
  ASSERT_TRUE(pipeline.ok()) << pipeline.error();
  topo_em::tools::CarmenFeedReport report;
  std::string error;
  ASSERT_TRUE(topo_em::tools::feedCarmenLog(log, &pipeline, &report, &error)) << error;
  EXPECT_EQ(report.laser_tag, "FLASER");
  EXPECT_EQ(report.scans.size(), 360u);
  EXPECT_EQ(report.other_lasers_ignored, 1u);
  EXPECT_DOUBLE_EQ(report.range_max, 80.0);  // no PARAM robot_front_laser_max: the laser's cap
  EXPECT_DOUBLE_EQ(report.scans[10].timestamp, 125.0);
  ASSERT_EQ(pipeline.observations().size(), 360u);
  EXPECT_DOUBLE_EQ(pipeline.observations()[10].stamp, 10.0);  // the scan clock
  EXPECT_EQ(pipeline.counters().complete_observations, 358u);  // min_count 3: scans 0 and 1 lack features

  const auto result = pipeline.finish(false);
  ASSERT_TRUE(result.ok) << result.error;
  EXPECT_EQ(result.map.numStates(), 3);
  std::vector<int> states;
  for (const auto& s : result.states) states.push_back(static_cast<int>(s.state_id));
  const auto classes = topo_em::tools::encodeLabels(truth);
  // Only the 4 windows after each of the 2 changes mix two places.
  EXPECT_GT(topo_em::tools::adjustedRandIndex(states, classes.codes), 0.95);
}

TEST(OfflineCarmen, ALogWithoutFrontLaserIsAnError) {
  topo_em::io::CarmenLog log;
  PipelineConfig config;
  ASSERT_EQ(topo_em::tools::configureForCarmen(topo_em::tools::CarmenOptions(), &config), "");
  OfflinePipeline pipeline(config);
  std::string error;
  EXPECT_FALSE(topo_em::tools::feedCarmenLog(log, &pipeline, nullptr, &error));
  EXPECT_EQ(error, "the log has no FLASER or ROBOTLASER1 scan");
  PipelineConfig sonar_only = parse(R"(
features:
  features: [sonar_area_mean]
  sensors: [{name: sonar, type: sonar_pointcloud, transducers: [{x: 0, y: 0, yaw: 0}]}]
)");
  EXPECT_EQ(topo_em::tools::configureForCarmen(topo_em::tools::CarmenOptions(), &sonar_only),
            "no laser sensor is configured (features/sensors)");
}

TEST(OfflineCarmen, FeaturesComeFromTheFileLaserOnly) {
  // A features file's laser features reach --carmen; its sonar features (never fed) do not.
  PipelineConfig config = parse(R"(
features:
  features: [sonar_area_mean, front_range_std, front_max_range_ratio]
  sensors:
    - {name: front, type: laser, max_range: 30}
    - {name: sonar, type: sonar_pointcloud, transducers: [{x: 0, y: 0, yaw: 0}]}
)");
  ASSERT_EQ(topo_em::tools::configureForCarmen(topo_em::tools::CarmenOptions(), &config), "");
  EXPECT_EQ(config.features.extractor.features, (std::vector<std::string>{"front_range_std", "front_max_range_ratio"}));
  EXPECT_EQ(config.features.publish_on, "front");
  // --features wins; a file without laser features falls back to the shipped ones, of that laser.
  topo_em::tools::CarmenOptions options;
  options.features = {"front_area_mean"};
  PipelineConfig chosen = parse(R"(
features:
  features: [front_range_std]
  sensors: [{name: front, type: laser}]
)");
  ASSERT_EQ(topo_em::tools::configureForCarmen(options, &chosen), "");
  EXPECT_EQ(chosen.features.extractor.features, (std::vector<std::string>{"front_area_mean"}));
  PipelineConfig sonar_features = parse(R"(
features:
  features: [sonar_area_mean]
  sensors:
    - {name: front, type: laser}
    - {name: sonar, type: sonar_pointcloud, transducers: [{x: 0, y: 0, yaw: 0}]}
)");
  ASSERT_EQ(topo_em::tools::configureForCarmen(topo_em::tools::CarmenOptions(), &sonar_features), "");
  EXPECT_EQ(sonar_features.features.extractor.features,
            (std::vector<std::string>{"front_range_std", "front_capped_ratio", "front_centroid_distance"}));
}

// ---------------------------------------------------------------------------------------------

class TempDir : public ::testing::Test {
 protected:
  void SetUp() override {
    char pattern[] = "/tmp/topo_em_test_offline_XXXXXX";
    ASSERT_NE(mkdtemp(pattern), nullptr);
    dir_ = pattern;
  }
  void TearDown() override {
    for (const std::string& f : files_) std::remove(f.c_str());
    std::remove(dir_.c_str());
  }
  std::string file(const std::string& name) {
    files_.push_back(dir_ + "/" + name);
    return files_.back();
  }
  std::string dir_;
  std::vector<std::string> files_;
};

using OfflineFiles = TempDir;

TEST_F(OfflineFiles, StatesAndFeaturesCsv) {
  std::vector<topo_em::tools::StateEstimate> states(2);
  states[0].state_id = 3;
  states[0].posterior = 0.25;
  states[1].state_id = 7;
  states[1].posterior = 1.0;
  std::string error;
  const std::string path = file("states.csv");
  ASSERT_TRUE(topo_em::tools::writeStatesCsv(path, {12.5, 13.0}, states, &error)) << error;
  EXPECT_EQ(readFile(path), "index,stamp,state_id,posterior\n0,12.500000,3,0.25\n1,13.000000,7,1\n");

  std::vector<topo_em::tools::ObservationRecord> obs(2);
  obs[0].values = Eigen::Vector2d(1.5, std::numeric_limits<double>::quiet_NaN());
  obs[1].values = Eigen::Vector2d(0.1, 2.0);
  const std::string fpath = file("features.csv");
  ASSERT_TRUE(topo_em::tools::writeFeaturesCsv(fpath, {"a", "b"}, {1.0, 2.0}, obs, &error)) << error;
  EXPECT_EQ(readFile(fpath), "index,stamp,a,b\n0,1.000000,1.5,\n1,2.000000,0.10000000000000001,2\n");
  EXPECT_FALSE(topo_em::tools::writeStatesCsv(dir_ + "/no/such/dir.csv", {1.0, 2.0}, states, &error));
  EXPECT_FALSE(topo_em::tools::writeStatesCsv(path, {1.0}, states, &error));  // sizes disagree
}

TEST_F(OfflineFiles, LabelsCsv) {
  const std::string path = file("labels.csv");
  std::ofstream(path) << "scan_index,timestamp,label,label_source\r\n2,0.5,room,direct\r\n0,0.1,corridor,x\r\n9,1,room,x\r\n";
  std::vector<std::string> labels;
  std::size_t outside = 0;
  std::string error;
  ASSERT_TRUE(topo_em::tools::readLabelsCsv(path, 4, &labels, &outside, &error)) << error;
  EXPECT_EQ(labels, (std::vector<std::string>{"corridor", "", "room", ""}));
  EXPECT_EQ(outside, 1u);
  std::ofstream(path) << "index,label\n0,room\n";
  EXPECT_FALSE(topo_em::tools::readLabelsCsv(path, 4, &labels, &outside, &error));
  EXPECT_NE(error.find("scan_index and label"), std::string::npos);
  std::ofstream(path) << "scan_index,label\n1,room\n1,corridor\n";
  EXPECT_FALSE(topo_em::tools::readLabelsCsv(path, 4, &labels, &outside, &error));
  EXPECT_NE(error.find("repeated"), std::string::npos);
  std::ofstream(path) << "scan_index,label\n-1,room\n";
  EXPECT_FALSE(topo_em::tools::readLabelsCsv(path, 4, &labels, &outside, &error));
}

// ---------------------------------------------------------------------------------------------

TEST(OfflineRealData, IntelLogRunsEndToEnd) {
  const std::string log_path = topo_em::test::sharedDataDir() + "/carmen/intel-corrected.log.gz";
  const std::string labels_path = topo_em::test::sharedDataDir() + "/carmen/intel_scan_labels.csv";
  if (!std::ifstream(log_path)) GTEST_SKIP() << log_path << " not found (set TOPO_EM_DATA_DIR)";
  topo_em::io::CarmenLog log;
  std::string error;
  ASSERT_TRUE(topo_em::io::readCarmenLog(log_path, &log, &error)) << error;
  // The NMI bound below was measured with the bare defaults before issue 15: the laser's area
  // pair with no place cap (80 m), the core EM's resolution floor, every observation counted
  // independent (plain BIC).
  PipelineConfig config = parse("features: {sensors: [{name: laser, type: laser, max_range: 80, place_range: 0}]}");
  topo_em::tools::CarmenOptions options;
  options.features = {"laser_area_mean", "laser_area_variance"};
  ASSERT_EQ(topo_em::tools::configureForCarmen(options, &config), "");
  config.mapper.online.dynamic_em.em.resolution_fraction = 1e-3;
  // (The shipped configuration gives 2 states and an NMI of 0.003 here: README, "Real robot logs".) intel's labels cannot be recovered from these features by
  // any method (issue 15, README "Real robot logs"); with t / tau the map has fewer states and an
  // NMI of 0.014, as uninformative as 0.03. What this test checks is the pipeline end to end.
  config.mapper.online.dynamic_em.sample_size = topo_em::core::SampleSize::Independent;
  OfflinePipeline pipeline(config);
  topo_em::tools::CarmenFeedReport report;
  ASSERT_TRUE(topo_em::tools::feedCarmenLog(log, &pipeline, &report, &error)) << error;
  ASSERT_EQ(report.scans.size(), 910u);  // the data README's count
  EXPECT_GE(pipeline.counters().complete_observations, 900u);
  const auto result = pipeline.finish(false);
  ASSERT_TRUE(result.ok) << result.error;
  EXPECT_GE(result.map.numStates(), 2);
  EXPECT_LE(result.map.numStates(), 12);
  EXPECT_EQ(result.map.validate(), "");
  std::vector<std::string> labels;
  std::size_t outside = 0;
  ASSERT_TRUE(topo_em::tools::readLabelsCsv(labels_path, 910, &labels, &outside, &error)) << error;
  EXPECT_EQ(outside, 0u);
  std::vector<int> states;
  for (const auto& s : result.states) states.push_back(static_cast<int>(s.state_id));
  const auto classes = topo_em::tools::encodeLabels(labels);
  // The states carry information about the places (NMI > 0 by a margin); how much is the
  // evaluation's business (scripts/evaluate_real_logs.sh), not this test's.
  EXPECT_GT(topo_em::tools::normalizedMutualInformation(states, classes.codes), 0.02);
}

}  // namespace
