// The nodelets and the offline tool read their parameters with the same readers
// (param_tables.h) over two sources: the parameter server (ros/params.h) and YAML files
// typed without a master (tools/offline_pipeline.h). This rostest loads the same YAML text both
// ways -- through `rosparam load` (PyYAML's typing, as roslaunch does) into the server, and
// through the offline parser -- and checks that both accept or refuse it alike (with the same
// message, for the sensor list) and, when they accept, produce the same Params, field by field.
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <regex>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <ros/ros.h>
#include <unistd.h>

#include "topo_em/ros/params.h"
#include "topo_em/tools/offline_pipeline.h"
#include "../repo_files.h"
#include "rosparam_load.h"

using topo_em::tools::ConfigSection;
using topo_em::tools::PipelineConfig;

namespace {

using topo_em::test::readFile;
using topo_em::test::repoDir;

// `rosparam load` of the text into namespace ns, as <rosparam command="load"> does.
void rosparamLoad(const std::string& yaml, const std::string& ns) {
  char path[] = "/tmp/topo_em_offline_params_XXXXXX";
  const int fd = mkstemp(path);
  ASSERT_GE(fd, 0);
  close(fd);
  std::ofstream(path) << yaml;
  topo_em::test::rosparamLoadFile(path, ns);
  std::remove(path);
}

// What the three nodelets read: their readers of param_tables.h over the parameter server.
struct NodeletParams {
  bool features_ok = false, mapper_ok = false, localizer_ok = false;
  std::string error;
  topo_em::FeaturesConfig features;
  topo_em::MapperNodeParams mapper;
  topo_em::LocalizerNodeParams localizer;
};

NodeletParams readNodelets(const std::string& ns, bool with_features) {
  using topo_em::RosParamSource;
  NodeletParams p;
  std::string e;
  if (with_features)
    p.features_ok = topo_em::readParams(RosParamSource(ros::NodeHandle(ns + "/features")), &p.features, &e);
  p.mapper_ok = topo_em::readParams(RosParamSource(ros::NodeHandle(ns + "/mapper")), &p.mapper, &e);
  p.localizer_ok = topo_em::readParams(RosParamSource(ros::NodeHandle(ns + "/localizer")), &p.localizer, &e);
  p.error = e;
  return p;
}

void expectSameFeatures(const topo_em::FeaturesConfig& a, const topo_em::tools::FeaturesSection& b) {
  ASSERT_EQ(a.sources.size(), b.sources.size());
  ASSERT_EQ(a.extractor.sensors.size(), b.extractor.sensors.size());
  for (std::size_t k = 0; k < a.sources.size(); ++k) {
    SCOPED_TRACE("sensor " + std::to_string(k));
    const auto& x = a.sources[k];
    const auto& y = b.sources[k];
    EXPECT_EQ(x.name, y.name);
    EXPECT_EQ(x.topic, y.topic);
    EXPECT_EQ(x.type, y.type);
    EXPECT_EQ(x.kind, y.kind);
    EXPECT_DOUBLE_EQ(x.laser.max_range, y.laser.max_range);
    EXPECT_EQ(x.laser.min_valid_beams, y.laser.min_valid_beams);
    EXPECT_DOUBLE_EQ(x.laser.min_valid_fraction, y.laser.min_valid_fraction);
    EXPECT_EQ(x.laser.min_returns, y.laser.min_returns);
    EXPECT_EQ(x.laser.nan_is_no_return, y.laser.nan_is_no_return);
    EXPECT_DOUBLE_EQ(x.laser.jump_threshold, y.laser.jump_threshold);
    EXPECT_DOUBLE_EQ(x.laser.place_range, y.laser.place_range);
    ASSERT_EQ(x.sonar.transducers.size(), y.sonar.transducers.size());
    for (std::size_t t = 0; t < x.sonar.transducers.size(); ++t) {
      EXPECT_DOUBLE_EQ(x.sonar.transducers[t].x, y.sonar.transducers[t].x);
      EXPECT_DOUBLE_EQ(x.sonar.transducers[t].y, y.sonar.transducers[t].y);
      EXPECT_DOUBLE_EQ(x.sonar.transducers[t].yaw, y.sonar.transducers[t].yaw);
      EXPECT_DOUBLE_EQ(x.sonar.transducers[t].aperture, y.sonar.transducers[t].aperture);
      EXPECT_DOUBLE_EQ(x.sonar.transducers[t].min_range, y.sonar.transducers[t].min_range);
      EXPECT_DOUBLE_EQ(x.sonar.transducers[t].max_range, y.sonar.transducers[t].max_range);
    }
    EXPECT_EQ(x.transducer_frames, y.transducer_frames);
    const auto& s = a.extractor.sensors[k];
    const auto& r = b.extractor.sensors[k];
    EXPECT_EQ(s.name, r.name);
    EXPECT_EQ(s.kind, r.kind);
    EXPECT_DOUBLE_EQ(s.timeout, r.timeout);
    EXPECT_DOUBLE_EQ(s.max_range, r.max_range);
    EXPECT_DOUBLE_EQ(s.max_area, r.max_area);
  }
  EXPECT_EQ(a.extractor.features, b.extractor.features);
  EXPECT_DOUBLE_EQ(a.extractor.window, b.extractor.window);
  EXPECT_EQ(a.extractor.min_count, b.extractor.min_count);
  EXPECT_DOUBLE_EQ(a.extractor.time_reset_threshold, b.extractor.time_reset_threshold);
  EXPECT_EQ(a.base_frame, b.base_frame);
  EXPECT_EQ(a.publish_on, b.publish_on);
  EXPECT_DOUBLE_EQ(a.publish_rate, b.publish_rate);
  EXPECT_DOUBLE_EQ(a.min_publish_interval, b.min_publish_interval);
  EXPECT_DOUBLE_EQ(a.sync.slop, b.sync.slop);
  EXPECT_DOUBLE_EQ(a.sync.wall_timeout, b.sync.wall_timeout);
  EXPECT_DOUBLE_EQ(a.sync.time_reset_threshold, b.sync.time_reset_threshold);
}

void expectSameMapperAndLocalizer(const NodeletParams& a, const PipelineConfig& b) {
  const auto& x = a.mapper.online.dynamic_em;
  const auto& y = b.mapper.online.dynamic_em;
  EXPECT_EQ(x.initial_states, y.initial_states);
  EXPECT_EQ(x.max_states, y.max_states);
  EXPECT_EQ(x.entropy_mode, y.entropy_mode);
  EXPECT_DOUBLE_EQ(x.entropy_threshold, y.entropy_threshold);
  EXPECT_EQ(x.new_state_init, y.new_state_init);
  EXPECT_DOUBLE_EQ(x.penalty_factor, y.penalty_factor);
  EXPECT_EQ(x.oscillation_interval, y.oscillation_interval);
  EXPECT_EQ(x.search_period, y.search_period);
  EXPECT_DOUBLE_EQ(x.search_fraction, y.search_fraction);
  EXPECT_EQ(x.novelty_observations, y.novelty_observations);
  EXPECT_EQ(x.oscillation_threshold, y.oscillation_threshold);
  EXPECT_EQ(x.max_outer_steps, y.max_outer_steps);
  EXPECT_EQ(x.store_capacity, y.store_capacity);
  EXPECT_EQ(x.min_observations, y.min_observations);
  EXPECT_EQ(x.seed, y.seed);
  EXPECT_EQ(x.em.max_iterations, y.em.max_iterations);
  EXPECT_EQ(x.em.stability_window, y.em.stability_window);
  EXPECT_DOUBLE_EQ(x.em.delta_threshold, y.em.delta_threshold);
  EXPECT_EQ(x.em.feature_resolution, y.em.feature_resolution);
  EXPECT_DOUBLE_EQ(x.em.resolution_fraction, y.em.resolution_fraction);
  EXPECT_EQ(x.em.covariance_type, y.em.covariance_type);
  EXPECT_DOUBLE_EQ(a.mapper.online.transitions.dirichlet_alpha, b.mapper.online.transitions.dirichlet_alpha);
  EXPECT_DOUBLE_EQ(a.mapper.online.max_gap, b.mapper.online.max_gap);
  EXPECT_EQ(a.mapper.refit_period_observations, b.mapper.refit_period_observations);
  EXPECT_DOUBLE_EQ(a.mapper.refit_period, b.mapper.refit_period);
  EXPECT_EQ(a.mapper.features, b.mapper.features);
  EXPECT_EQ(a.mapper.feature_lower, b.mapper.feature_lower);
  EXPECT_EQ(a.mapper.feature_upper, b.mapper.feature_upper);
  EXPECT_EQ(a.mapper.map_file, b.mapper.map_file);
  EXPECT_EQ(a.mapper.load_map_on_start, b.mapper.load_map_on_start);
  EXPECT_EQ(a.mapper.save_map_on_shutdown, b.mapper.save_map_on_shutdown);
  EXPECT_EQ(a.mapper.queue_size, b.mapper.queue_size);
  EXPECT_EQ(a.mapper.worker.policy, b.mapper.worker.policy);
  EXPECT_EQ(a.mapper.worker.nice, b.mapper.worker.nice);
  EXPECT_DOUBLE_EQ(a.localizer.hmm.default_self_transition, b.localizer.default_self_transition);
  EXPECT_DOUBLE_EQ(a.localizer.hmm.transition_floor, b.localizer.transition_floor);
  EXPECT_DOUBLE_EQ(a.localizer.hmm.new_state_prior, b.localizer.new_state_prior);
  EXPECT_DOUBLE_EQ(a.localizer.hmm.max_log_emission_ratio, b.localizer.max_log_emission_ratio);
  EXPECT_EQ(a.localizer.hmm.initial_belief_from_weights, b.localizer.initial_belief_from_weights);
}

TEST(OfflineParamsAgree, ShippedNodeletFiles) {
  PipelineConfig mine;
  std::string error;
  const std::pair<ConfigSection, const char*> files[] = {
      {ConfigSection::kFeatures, "features"}, {ConfigSection::kMapper, "mapper"}, {ConfigSection::kLocalizer, "localizer"}};
  for (const auto& [section, name] : files) {
    const std::string text = readFile(repoDir() + "/launch/config/" + name + ".yaml");
    rosparamLoad(text, std::string("/shipped/") + name);
    ASSERT_TRUE(topo_em::tools::parseConfigSection(section, text, &mine, &error)) << name << ": " << error;
  }
  const NodeletParams theirs = readNodelets("/shipped", true);
  ASSERT_TRUE(theirs.features_ok && theirs.mapper_ok && theirs.localizer_ok) << theirs.error;
  expectSameFeatures(theirs.features, mine.features);
  expectSameMapperAndLocalizer(theirs, mine);
}

// Every key set, none to its default, written the ways YAML allows.
const char* const kNonDefault = R"(
features:
  features: [front_area_mean, front_compactness, ring_area_variance]
  window: 3
  min_count: 5
  time_reset_threshold: 1.5
  base_frame: robot
  publish_on: ring
  publish_rate: 4.0
  min_publish_interval: 0.25
  sync_slop: 0.02
  sync_timeout: 2
  sensors:
    - {name: front, type: laser, topic: /base_scan, timeout: 0.5, max_range: 25, field_of_view: 4.7,
       min_valid_beams: 20, min_valid_fraction: 0.25, nan_is_no_return: false, place_range: 12}
    - name: ring
      type: sonar_range
      timeout: 2
      transducers:
        - {frame: s0, x: 0.1, y: 0, yaw: 0, cone_angle: 0.35, min_range: 0.2, max_range: 3}
        - {x: -0.1, y: 0.05, yaw: 3.14159, max_range: 4.5}
mapper:
  initial_states: 3
  max_states: 9
  entropy_mode: paper
  entropy_threshold: -2.0
  new_state_init: combination
  penalty_factor: 4
  oscillation_interval: 5
  search_period: 4
  search_fraction: 0.3
  novelty_observations: 9
  oscillation_threshold: 2
  max_outer_steps: 0x20
  store_capacity: 5_000
  min_observations: 30
  seed: 17
  em_max_iterations: 250
  em_stability_window: 2
  em_delta_threshold: 2.5e-4
  em_feature_resolution: [0.5, 2.0]  # one per mapped feature (features below)
  em_resolution_fraction: 0.002
  covariance_type: tied
  dirichlet_alpha: 0.1
  max_gap: 7
  refit_period_observations: 25
  refit_period: 1.5
  features: [front_area_mean, ring_area_variance]
  feature_lower: [0, 0]
  feature_upper: [900.5, 100]
  map_file: ''
  load_map_on_start: off
  save_map_on_shutdown: yes
  queue_size: 50
  worker_policy: normal
  worker_nice: 5
localizer:
  default_self_transition: 0.75
  transition_floor: 0.002
  new_state_prior: 0.02
  max_log_emission_ratio: .inf
  initial_belief_from_weights: False
  map_file: "x"
  publish_map: on
  queue_size: 7
)";

// The same YAML text through both readers: the offline parser's verdict, config and message,
// and the nodelets' (the text loaded into namespace ns).
struct BothReaders {
  bool mine_ok = false;
  PipelineConfig mine;
  std::string error;
  NodeletParams theirs;
};

BothReaders readBoth(const std::string& text, const std::string& ns, bool with_features) {
  BothReaders r;
  rosparamLoad(text, ns);
  r.mine_ok = topo_em::tools::parsePipelineConfig(text, &r.mine, &r.error);
  r.theirs = readNodelets(ns, with_features);
  return r;
}

TEST(OfflineParamsAgree, EveryKeyChanged) {
  rosparamLoad(kNonDefault, "/nondefault");
  PipelineConfig mine;
  std::string error;
  ASSERT_TRUE(topo_em::tools::parsePipelineConfig(kNonDefault, &mine, &error)) << error;
  const NodeletParams theirs = readNodelets("/nondefault", true);
  ASSERT_TRUE(theirs.features_ok && theirs.mapper_ok && theirs.localizer_ok) << theirs.error;
  expectSameFeatures(theirs.features, mine.features);
  expectSameMapperAndLocalizer(theirs, mine);
  EXPECT_EQ(mine.mapper.online.dynamic_em.max_outer_steps, 32);  // the values themselves, once
  EXPECT_EQ(mine.mapper.online.dynamic_em.store_capacity, 5000u);
  EXPECT_EQ(mine.mapper.online.dynamic_em.em.covariance_type, topo_em::core::CovarianceType::Tied);
  EXPECT_DOUBLE_EQ(mine.features.sync.slop, 0.02);
  EXPECT_DOUBLE_EQ(mine.features.sync.wall_timeout, 2.0);
  EXPECT_DOUBLE_EQ(mine.features.sync.time_reset_threshold, 1.5);  // the extractor's, shared
  // The place cap: the calculator's, and the feature bounds of the 25 m laser are the 12 m cap's.
  EXPECT_DOUBLE_EQ(mine.features.sources[0].laser.place_range, 12.0);
  EXPECT_DOUBLE_EQ(mine.features.sources[0].laser.max_range, 25.0);
  EXPECT_DOUBLE_EQ(mine.features.extractor.sensors[0].max_range, 12.0);
  EXPECT_DOUBLE_EQ(mine.features.extractor.sensors[0].max_area, topo_em::core::laserMaxFreeArea(4.7, 12.0));
  EXPECT_TRUE(theirs.localizer.publish_map);  // a nodelet-only key (the tool localises on its own map)
}

// Scalars whose YAML 1.1 type is easy to get wrong: both readers must accept or refuse alike.
TEST(OfflineParamsAgree, ScalarTyping) {
  const std::vector<std::pair<std::string, bool>> cases = {  // (text, accepted)
      {"mapper: {em_delta_threshold: 1e-3}", false},  // a string in YAML 1.1
      {"mapper: {em_delta_threshold: 1.0e-3}", true},
      {"mapper: {em_delta_threshold: 1.5E+2}", true},
      {"mapper: {penalty_factor: 2}", true},           // an int, fine for a double
      {"mapper: {initial_states: 2.0}", false},        // a double, not an int
      {"mapper: {initial_states: 010}", true},         // octal 8
      {"mapper: {initial_states: +3}", true},
      {"mapper: {seed: '3'}", false},                  // quoted: a string
      {"mapper: {entropy_mode: 'paper', entropy_threshold: -0.5}", true},
      {"mapper: {features: [a, 'b']}", true},
      {"mapper: {features: [a, 1]}", false},
      {"mapper: {feature_lower: [1, 2.5, -3]}", true},
      {"mapper: {refit_period: -1.0}", false},         // the nodelet's own check
      {"mapper: {worker_policy: normal, worker_nice: -20}", true},
      {"mapper: {worker_policy: fifo}", false},        // core::WorkerPriority::validate()
      {"mapper: {worker_nice: 20}", false},
      {"mapper: {worker_policy: 1}", false},           // an int, not a string
      {"mapper: {queue_size: 1.5}", false},            // the node-level keys are typed alike too
      {"mapper: {map_file: 3}", false},
      {"mapper: {save_map_on_shutdown: 'yes'}", false},
      {"mapper: {refit_period_observations: 0}", false},
      {"mapper: {entropy_mode: paperish}", false},     // the string -> enum conversions
      {"mapper: {new_state_init: uniform}", true},
      {"mapper: {new_state_init: random}", false},
      {"mapper: {covariance_type: diagonal}", true},
      {"mapper: {covariance_type: spherical}", false},
      {"mapper: {covariance_type: 2}", false},
      // Refused at start (the mapper ran and refused every Observation): all that needs no bounds.
      {"mapper: {initial_states: 0}", false},
      {"mapper: {max_states: 1, initial_states: 2}", false},
      {"mapper: {store_capacity: 1}", false},
      {"mapper: {min_observations: 0}", false},
      {"mapper: {penalty_factor: 0.0}", false},
      {"mapper: {max_gap: -1.0}", false},
      {"mapper: {features: [a, b], em_feature_resolution: [0.1]}", false},  // 1 resolution, 2 features
      {"mapper: {features: [a, b], em_feature_resolution: [0.1, 0.2]}", true},
      {"mapper: {queue_size: -5}", false},
      {"localizer: {queue_size: -5}", false},
      {"localizer: {queue_size: '7'}", false},
      {"localizer: {map_file: [a]}", false},
      {"localizer: {publish_map: 1}", false},
      {"localizer: {initial_belief_from_weights: on}", true},
      {"localizer: {initial_belief_from_weights: NO}", true},
      {"localizer: {initial_belief_from_weights: 1}", false},
      {"localizer: {max_log_emission_ratio: 1_000.0}", true},
      {"localizer: {transition_floor: .5}", true},
      {"localizer: {default_self_transition: 1.5}", false},  // HmmParams::validate()
  };
  for (std::size_t k = 0; k < cases.size(); ++k) {
    const auto& [text, accepted] = cases[k];
    SCOPED_TRACE(text);
    const auto [mine_ok, mine, error, theirs] = readBoth(text, "/typing" + std::to_string(k), false);
    const bool theirs_ok = theirs.mapper_ok && theirs.localizer_ok;
    EXPECT_EQ(theirs_ok, accepted) << theirs.error;
    EXPECT_EQ(mine_ok, theirs_ok) << "offline: " << (mine_ok ? "accepted" : error)
                                  << "; nodelets: " << (theirs_ok ? "accepted" : theirs.error);
    if (mine_ok && theirs_ok) expectSameMapperAndLocalizer(theirs, mine);
  }
  // Two of the values, to be sure they went through as numbers of the right size.
  PipelineConfig octal;
  std::string error;
  ASSERT_TRUE(topo_em::tools::parsePipelineConfig(cases[5].first, &octal, &error)) << error;
  EXPECT_EQ(octal.mapper.online.dynamic_em.initial_states, 8);
}

// The sensor list: nested dictionaries and lists, typed and checked by the one reader of
// param_tables.h over both sources, which must agree on the message too (up to the
// namespace the server puts in front of the names).
TEST(OfflineParamsAgree, SensorEntries) {
  const std::string laser = "{name: l, type: laser, topic: scan}";
  const std::string ring = "[{frame: f0, x: 0.1, y: 0, yaw: 0}, {x: -0.1, y: 0, yaw: 3.1}]";
  const std::vector<std::pair<std::string, bool>> cases = {  // (features section, accepted)
      {"sensors: [" + laser + "]", true},
      {"sensors: []", false},
      {"sensors: {name: l}", false},                        // a dictionary, not a list
      {"sensors: [laser]", false},                          // an entry that is not a dictionary
      {"sensors: [{type: laser}]", false},                  // no name
      {"sensors: [{name: 3}]", false},                      // a wrong type inside an entry
      {"sensors: [{name: l, timeout: fast}]", false},
      {"sensors: [{name: l, max_range: 1e2}]", false},      // a string in YAML 1.1
      {"sensors: [{name: l, nan_is_no_return: 1}]", false},
      {"sensors: [{name: l, min_valid_beams: 2.0}]", false},
      {"sensors: [{name: l, min_valid_fraction: 1.5}]", false},  // LaserFreeAreaCalculator::Params::validate()
      {"sensors: [{name: l, place_range: 10}]", true},
      {"sensors: [{name: l, place_range: -1.0}]", false},    // LaserFreeAreaCalculator::Params::validate()
      {"sensors: [{name: l, place_range: near}]", false},
      {"sensors: [{name: l, type: lidar}]", false},         // sensor type -> enum
      {"sensors: [{name: s, type: sonar_range}]", false},   // no transducers
      {"sensors: [{name: s, type: sonar_range, transducers: []}]", false},
      {"sensors: [{name: s, type: sonar_range, transducers: [1, 2]}]", false},
      {"sensors: [{name: s, type: sonar_pointcloud2, transducers: " + ring + "}]", true},
      {"sensors: [{name: s, type: sonar_range, transducers: [{x: near}]}]", false},
      {"sensors: [{name: s, type: sonar_range, transducers: [{frame: 0}]}]", false},
      {"sensors: [{name: s, type: sonar_range, transducers: [{max_range: -1.0}]}]", false},  // Sonar...::validate()
      {"sensors: [{name: s, type: sonar_pointcloud, transducers_param: ring}]\nring: " + ring, true},
      {"sensors: [{name: s, type: sonar_pointcloud, transducers_param: ring}]\nring: [{x: 1, yaw: up}]", false},
      {"sensors: [" + laser + "]\npublish_on: sonar", false},
      {"sensors: [{name: s, type: sonar_range, transducers: [{frame: a}, {frame: b}, {frame: a}]}]", false},
      {"sensors: [{name: s, type: sonar_range, transducers: [{x: 1}, {frame: sonar_0}]}]", false},  // 0's default
      {"sensors: [" + laser + "]\npublish_rate: 0.5", true},
      {"sensors: [" + laser + "]\nbase_frame: ''", false},
      {"sensors: [" + laser + "]\npublish_rate: -1.0", false},
      {"sensors: [" + laser + "]\npublish_rate: .inf", false},   // a zero-period timer
      {"sensors: [" + laser + "]\npublish_rate: 1.0e-10", false},  // a period ros::Duration cannot hold
      {"sensors: [" + laser + "]\nmin_publish_interval: .inf", false},
      {"sensors: [" + laser + "]\nsync_slop: 0", true},  // no wait: arrival order
      {"sensors: [" + laser + "]\nsync_slop: -0.01", false},
      {"sensors: [" + laser + "]\nsync_slop: fast", false},
      {"sensors: [" + laser + "]\nsync_timeout: 0", false},  // a wall bound there must be
      {"sensors: [" + laser + "]\nsync_timeout: .nan", false},
      {"sensors: [" + laser + "]\nfeatures: l_area_mean", false},  // a string, not a list
  };
  for (std::size_t k = 0; k < cases.size(); ++k) {
    const auto& [section, accepted] = cases[k];
    const std::string text = "features:\n  " + std::regex_replace(section, std::regex("\n"), "\n  ") + "\n";
    SCOPED_TRACE(text);
    const std::string ns = "/sensors" + std::to_string(k);
    const auto [mine_ok, mine, error, theirs] = readBoth(text, ns, true);
    EXPECT_EQ(theirs.features_ok, accepted) << theirs.error;
    EXPECT_EQ(mine_ok, theirs.features_ok) << "offline: " << (mine_ok ? "accepted" : error)
                                           << "; nodelets: " << (theirs.features_ok ? "accepted" : theirs.error);
    if (mine_ok && theirs.features_ok) expectSameFeatures(theirs.features, mine.features);
    if (!mine_ok && !theirs.features_ok) {
      EXPECT_EQ(std::regex_replace(theirs.error, std::regex(ns + "/"), ""), error);
    }
  }
}

// Offline, keys no reader asks for are warned about, at any depth; the keys a reader reached
// (also through transducers_param) are not.
TEST(OfflineParamsAgree, UnusedKeysAreWarnedAbout) {
  PipelineConfig config;
  std::string error;
  std::vector<std::string> warnings;
  ASSERT_TRUE(topo_em::tools::parseConfigSection(ConfigSection::kFeatures, R"(
sensors:
  - {name: l, timout: 1.0}
  - {name: s, type: sonar_range, max_range: 3.0, transducers_param: ring}
ring: [{x: 0.1, y: 0, yaw: 0, aperture: 0.4}]
)", &config, &error, &warnings)) << error;
  EXPECT_EQ(warnings, (std::vector<std::string>{
                          "parameter features/sensors[0].timout is not a parameter of this nodelet: ignored",
                          "parameter features/sensors[1].max_range is not a parameter of this nodelet: ignored",
                          "parameter features/ring[0].aperture is not a parameter of this nodelet: ignored"}));
  ASSERT_EQ(config.features.sources.size(), 2u);
  EXPECT_EQ(config.features.sources[1].sonar.transducers.size(), 1u);
}

}  // namespace

int main(int argc, char** argv) {
  testing::InitGoogleTest(&argc, argv);
  ros::init(argc, argv, "test_offline_params");
  ros::NodeHandle keep_alive;  // the node stays up for the whole test
  return RUN_ALL_TESTS();
}
