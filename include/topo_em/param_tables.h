// The nodelets' parameters, once: every key, its type, the string -> enum conversions and every
// check, read from any "source". The nodelets read the ROS parameter server through
// ros/params.h's RosParamSource; the offline tool reads YAML files without a master through its
// own YAML-1.1-typed source (tools/offline_pipeline.cpp). Defaults stay in the structs'
// in-class initialisers: a key that is not set keeps them. ROS-free, header-only.
//
// A Source provides, for T in {double, int, bool, std::string, std::vector<double>,
// std::vector<std::string>}:
//   bool get(const std::string& key, T* value, std::string* error) const;
//       absent key: true, *value untouched; wrong type: false, *error names the key. An int is
//       accepted for a double.
//   bool has(const std::string& key) const;
//   Source member(const std::string& key) const;  // nested value (absent: an empty Source)
//   std::size_t size() const;                     // elements when a list, else 0
//   Source element(std::size_t k) const;          // k < size()
//   bool isDict() const;
//   std::string where() const;                    // this value's name in messages
//   /// The parameter named `param` (as the node resolves names), which this dictionary's `key`
//   /// names; false with *error when it cannot be read.
//   bool lookup(const std::string& key, const std::string& param, Source* out, std::string* error) const;
#pragma once

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "topo_em/core/dynamic_em.h"
#include "topo_em/core/features.h"
#include "topo_em/core/free_area.h"
#include "topo_em/core/hmm.h"
#include "topo_em/core/online_mapper.h"
#include "topo_em/core/stamp_sync.h"
#include "topo_em/core/transitions.h"
#include "topo_em/core/worker_priority.h"

namespace topo_em {

// The shipped configuration (issue 15: what did best on the buildings benchmark and the CARMEN
// logs) is these structs' defaults: the nodelets started without a parameter file, the offline
// tool's bare --carmen and launch/config/*.yaml all give the same map.
// test_shipped_defaults fails when the files and these defaults drift apart, listing the keys
// that differ on purpose (sensor geometry, the paper preset's keys) with the reason. The core
// classes keep the paper's neutral defaults (no place cap, its 4-vector, a 1e-3 resolution
// floor), which their unit tests and equations describe.
namespace defaults {
/// Laser scan geometry under a 20 m place cap [m] (features.yaml's laser place_range).
constexpr double kPlaceRange = 20.0;
/// Beams without return count at this range unless a sensor says otherwise [m] (SICK LMS 2xx).
constexpr double kLaserMaxRange = 80.0;
/// The features, for the laser named `laser`: its range std, capped-beam share and centroid distance.
inline std::vector<std::string> features(const std::string& laser = "laser") {
  return {laser + "_range_std", laser + "_capped_ratio", laser + "_centroid_distance"};
}
/// publish_on messages closer than this to the last published one are skipped [s]: the
/// mapper's store and re-fit periods assume ~10 Hz observations.
constexpr double kMinPublishInterval = 0.1;
/// The smallest state std as a fraction of a feature's spread [1]: places, not metres (mapper.yaml).
constexpr double kResolutionFraction = 0.2;

inline core::LaserFreeAreaCalculator::Params laser() {
  core::LaserFreeAreaCalculator::Params p;
  p.place_range = kPlaceRange;
  return p;
}
inline core::FeatureExtractor::Params extractor() {
  core::FeatureExtractor::Params p;
  p.features = features();
  return p;
}
inline core::OnlineMapperParams online() {
  core::OnlineMapperParams p;
  p.dynamic_em.em.resolution_fraction = kResolutionFraction;
  return p;
}
}  // namespace defaults

/// One sensor input of the features nodelet (an entry of `sensors`).
struct SensorInput {
  enum Type { kLaserScan, kSonarRange, kSonarPointCloud, kSonarPointCloud2 };
  std::string name;   ///< feature prefix, e.g. "laser"
  std::string topic;  ///< relative topic name, e.g. "scan"
  Type type = kLaserScan;
  core::SensorKind kind = core::SensorKind::kLaser;
  core::LaserFreeAreaCalculator::Params laser = defaults::laser();  ///< place_range 20 m
  core::SonarFreeAreaCalculator::Params sonar;  ///< transducers in base_frame
  std::vector<std::string> transducer_frames;   ///< frame_id of each transducer (Range input)
};

/// "laser", "sonar_range", "sonar_pointcloud", "sonar_pointcloud2" (the parameter spelling).
inline const char* toString(SensorInput::Type type) {
  switch (type) {
    case SensorInput::kLaserScan: return "laser";
    case SensorInput::kSonarRange: return "sonar_range";
    case SensorInput::kSonarPointCloud: return "sonar_pointcloud";
    case SensorInput::kSonarPointCloud2: return "sonar_pointcloud2";
  }
  return "?";
}

/// Everything the features nodelet reads.
struct FeaturesConfig {
  /// sensors (aligned with `sources`), features (defaults::features()), window, ...
  core::FeatureExtractor::Params extractor = defaults::extractor();
  std::vector<SensorInput> sources;
  std::string base_frame = "base_link";  ///< frame of the sonar geometry and the Observation
  std::string publish_on;                ///< publish one observation per message of this sensor ("" = the first)
  double publish_rate = 0.0;             ///< > 0: publish at this rate instead [Hz]
  /// publish_on messages closer than this to the last published one are not published on
  /// (core::StampDecimator) [s]; 0 = every message. Default 0.1: the mapper's store and re-fit
  /// periods assume ~10 Hz observations.
  double min_publish_interval = defaults::kMinPublishInterval;
  /// sync_slop [s of stamp time], sync_timeout [s of wall time]: how long a reading waits for
  /// the other sensors' older ones (core::StampSync). time_reset_threshold is the extractor's.
  core::StampSync::Params sync;
};

/// Everything the mapper nodelet reads. The feature bounds of online.dynamic_em are not read:
/// they come with the observations (Feature.lower/upper), overridden by feature_lower/upper.
struct MapperNodeParams {
  core::OnlineMapperParams online = defaults::online();  ///< em.resolution_fraction 0.2
  /// Refit after this many observations [observations] and/or this much stamp time [s] (0 = off).
  int refit_period_observations = 50;
  double refit_period = 0.0;
  /// Of those, run the ones at which the observations since the last re-fit are >= this x the
  /// store [1], or the last re-fit is refit_max_interval [s] old (core::RefitScheduleParams).
  double refit_growth = core::RefitScheduleParams().growth;
  double refit_max_interval = core::RefitScheduleParams().max_interval;
  std::vector<std::string> features;  ///< features to map, in order; empty = all
  std::vector<double> feature_lower;  ///< bound overrides [feature units], empty or one per feature
  std::vector<double> feature_upper;
  std::string map_file;  ///< save_map/load_map default, and the map of load/save_map_on_*
  bool load_map_on_start = false;
  bool save_map_on_shutdown = false;
  int queue_size = 1000;       ///< observation subscriber queue [messages]
  core::WorkerPriority worker;  ///< worker_policy, worker_nice

  /// "" or what is wrong: the node-level checks, and online.validate() on all it can check
  /// before the feature bounds are known (they come with the first Observation), so that a bad
  /// value stops the mapper at start rather than at every Observation.
  std::string validate() const {
    if (queue_size < 0) return "queue_size must be >= 0";
    if (std::string problem = worker.validate(); !problem.empty()) return problem;
    if (std::string problem = refitSchedule().validate(); !problem.empty()) return problem;
    core::OnlineMapperParams probe = online;  // placeholder bounds of the M known now
    const Eigen::Index m = !features.empty() ? static_cast<Eigen::Index>(features.size())
                           : std::max<Eigen::Index>(1, online.dynamic_em.em.feature_resolution.size());
    probe.dynamic_em.feature_lower = Eigen::VectorXd::Zero(m);
    probe.dynamic_em.feature_upper = Eigen::VectorXd::Ones(m);
    return probe.validate();
  }
  /// The core schedule's parameters (the nodelet's start values; dynamic_reconfigure may change them).
  core::RefitScheduleParams refitSchedule() const {
    core::RefitScheduleParams s;
    s.period_observations = refit_period_observations;
    s.period_seconds = refit_period;
    s.growth = refit_growth;
    s.max_interval = refit_max_interval;
    return s;
  }
};

/// Everything the localizer nodelet reads.
struct LocalizerNodeParams {
  core::HmmParams hmm;
  std::string map_file;  ///< non-empty: localisation-only mode with this saved map
  bool publish_map = false;  ///< with map_file: publish it on topo_map (latched), for rviz, when no mapper does
  int queue_size = 100;  ///< observation subscriber queue [messages]
};

namespace param_tables {

inline bool fail(const std::string& message, std::string* error) {
  if (error) *error = message;
  return false;
}

template <class Source>
bool validated(const Source& src, const std::string& problem, std::string* error) {
  return problem.empty() || fail("parameters under " + src.where() + ": " + problem, error);
}

/// Sets *out to the value of `values` whose toString() is `text`; else "" -> a message listing them.
template <class Enum, std::size_t N>
std::string fromString(const std::string& key, const std::string& text, const Enum (&values)[N], bool quoted,
                       Enum* out) {
  std::string list;
  for (std::size_t k = 0; k < N; ++k) {
    if (text == toString(values[k])) {
      *out = values[k];
      return "";
    }
    const std::string q = quoted ? "\"" : "";
    list += (k == 0 ? "" : k + 1 == N ? " or " : ", ") + q + toString(values[k]) + q;
  }
  return key + " must be " + list + ", not \"" + text + "\"";
}

/// A laser input's feature bounds (sc->max_range, sc->max_area) from its calculator's max_range
/// (> 0) and place cap over `field_of_view` [rad]: the place cap's when one is set (the
/// features cannot exceed it).
inline void laserBounds(const core::LaserFreeAreaCalculator::Params& laser, double field_of_view,
                        core::SensorConfig* sc) {
  sc->max_range = laser.place_range > 0.0 ? std::min(laser.max_range, laser.place_range) : laser.max_range;
  sc->max_area = core::laserMaxFreeArea(field_of_view, sc->max_range);
}

/// ~sample_size's text -> *out: "" or what is wrong (the parameter reader and dynamic_reconfigure).
inline std::string sampleSizeFromString(const std::string& text, core::SampleSize* out) {
  static constexpr core::SampleSize kSizes[] = {core::SampleSize::Effective, core::SampleSize::Independent};
  return fromString("sample_size", text, kSizes, true, out);
}

/// ~covariance_type's text -> *out: "" or what is wrong.
inline std::string covarianceTypeFromString(const std::string& text, core::CovarianceType* out) {
  static constexpr core::CovarianceType kTypes[] = {core::CovarianceType::Full, core::CovarianceType::Diagonal,
                                                    core::CovarianceType::Tied, core::CovarianceType::TiedDiagonal};
  return fromString("covariance_type", text, kTypes, true, out);
}

template <class Source>
bool readTransducers(const Source& list, SensorInput* in, std::string* error) {
  if (list.size() == 0)
    return fail(list.where() + " must be a non-empty list of {frame, x, y, yaw, cone_angle, min_range, max_range}",
                error);
  for (std::size_t t = 0; t < list.size(); ++t) {
    const Source e = list.element(t);
    if (!e.isDict()) return fail(e.where() + " must be a dictionary", error);
    core::SonarTransducer tr;
    tr.aperture = 0.5236;  // 30 degrees: Polaroid 6500 series
    tr.max_range = 5.0;
    std::string frame = "sonar_" + std::to_string(t);
    if (!(e.get("frame", &frame, error) && e.get("x", &tr.x, error) && e.get("y", &tr.y, error) &&
          e.get("yaw", &tr.yaw, error) && e.get("cone_angle", &tr.aperture, error) &&
          e.get("min_range", &tr.min_range, error) && e.get("max_range", &tr.max_range, error)))
      return false;
    // Range messages are told apart by frame_id: a repeated frame would credit one cone's echoes
    // to the other and leave it silent.
    for (std::size_t u = 0; u < in->transducer_frames.size(); ++u)
      if (in->transducer_frames[u] == frame)
        return fail(e.where() + ": frame '" + frame + "' is transducer " + std::to_string(u) +
                        "'s already (each transducer needs its own frame)",
                    error);
    in->sonar.transducers.push_back(tr);
    in->transducer_frames.push_back(frame);
  }
  return true;
}

/// One entry of `sensors`: the input and what the extractor needs to know of it.
template <class Source>
bool readSensor(const Source& v, SensorInput* in, core::SensorConfig* sc, std::string* error) {
  std::string type = toString(in->type);
  double field_of_view = M_PI;
  sc->max_range = defaults::kLaserMaxRange;
  if (!(v.get("name", &in->name, error) && v.get("type", &type, error) && v.get("topic", &in->topic, error) &&
        v.get("timeout", &sc->timeout, error)))
    return false;
  if (in->name.empty()) return fail(v.where() + ".name must be set", error);
  if (in->topic.empty()) in->topic = in->name;
  static constexpr SensorInput::Type kTypes[] = {SensorInput::kLaserScan, SensorInput::kSonarRange,
                                                 SensorInput::kSonarPointCloud, SensorInput::kSonarPointCloud2};
  if (const std::string problem = fromString(v.where() + ".type", type, kTypes, false, &in->type); !problem.empty())
    return fail(problem, error);
  in->kind = in->type == SensorInput::kLaserScan ? core::SensorKind::kLaser : core::SensorKind::kSonar;
  std::string problem;
  if (in->kind == core::SensorKind::kLaser) {
    if (!(v.get("max_range", &sc->max_range, error) && v.get("field_of_view", &field_of_view, error) &&
          v.get("min_valid_beams", &in->laser.min_valid_beams, error) &&
          v.get("min_valid_fraction", &in->laser.min_valid_fraction, error) &&
          v.get("nan_is_no_return", &in->laser.nan_is_no_return, error) &&
          v.get("place_range", &in->laser.place_range, error)))
      return false;
    in->laser.max_range = sc->max_range;
    problem = in->laser.validate();
    laserBounds(in->laser, field_of_view, sc);
  } else {
    // transducers_param names a parameter holding the list (e.g. one the simulator wrote); it
    // wins over an inline `transducers`.
    std::string transducers_param;
    if (!v.get("transducers_param", &transducers_param, error)) return false;
    Source list;
    if (!transducers_param.empty()) {
      if (!v.lookup("transducers_param", transducers_param, &list, error)) return false;
    } else if (v.has("transducers")) {
      list = v.member("transducers");
    } else {
      return fail(v.where() + ".transducers must list the ring's transducers (or transducers_param name a "
                              "parameter holding the list)",
                  error);
    }
    if (!readTransducers(list, in, error)) return false;
    problem = in->sonar.validate();
    if (problem.empty()) {
      const core::SonarFreeAreaCalculator calc(in->sonar);
      sc->max_range = calc.maxRange();
      sc->max_area = calc.maxArea();
    }
  }
  if (!problem.empty()) return fail(v.where() + ": " + problem, error);
  sc->name = in->name;
  sc->kind = in->kind;
  return true;
}

}  // namespace param_tables

/// HMM localizer parameters (see core::HmmParams), validated.
template <class Source>
bool readParams(const Source& src, core::HmmParams* p, std::string* error) {
  return src.get("default_self_transition", &p->default_self_transition, error) &&
         src.get("transition_floor", &p->transition_floor, error) &&
         src.get("new_state_prior", &p->new_state_prior, error) &&
         src.get("max_log_emission_ratio", &p->max_log_emission_ratio, error) &&
         src.get("initial_belief_from_weights", &p->initial_belief_from_weights, error) &&
         param_tables::validated(src, p->validate(), error);
}

/// Transition estimation parameters (see core::TransitionParams), validated.
template <class Source>
bool readParams(const Source& src, core::TransitionParams* p, std::string* error) {
  return src.get("dirichlet_alpha", &p->dirichlet_alpha, error) && param_tables::validated(src, p->validate(), error);
}

/// Dynamic EM parameters (see core::DynamicEmParams; EM ones under em_*). Only p->em is
/// validated: the rest needs the feature bounds, which are not parameters.
template <class Source>
bool readParams(const Source& src, core::DynamicEmParams* p, std::string* error) {
  std::string entropy_mode = core::toString(p->entropy_mode);
  std::string new_state_init = core::toString(p->new_state_init);
  std::string sample_size = core::toString(p->sample_size);
  std::string covariance_type = core::toString(p->em.covariance_type);
  int store_capacity = static_cast<int>(p->store_capacity);
  int min_observations = static_cast<int>(p->min_observations);
  int seed = static_cast<int>(p->seed);
  std::vector<double> resolution(p->em.feature_resolution.data(),
                                 p->em.feature_resolution.data() + p->em.feature_resolution.size());
  if (!(src.get("initial_states", &p->initial_states, error) && src.get("max_states", &p->max_states, error) &&
        src.get("entropy_mode", &entropy_mode, error) && src.get("entropy_threshold", &p->entropy_threshold, error) &&
        src.get("new_state_init", &new_state_init, error) && src.get("penalty_factor", &p->penalty_factor, error) &&
        src.get("sample_size", &sample_size, error) &&
        src.get("oscillation_interval", &p->oscillation_interval, error) &&
        src.get("oscillation_threshold", &p->oscillation_threshold, error) &&
        src.get("max_outer_steps", &p->max_outer_steps, error) && src.get("search_period", &p->search_period, error) &&
        src.get("search_fraction", &p->search_fraction, error) &&
        src.get("novelty_observations", &p->novelty_observations, error) &&
        src.get("store_capacity", &store_capacity, error) && src.get("min_observations", &min_observations, error) &&
        src.get("seed", &seed, error) && src.get("em_max_iterations", &p->em.max_iterations, error) &&
        src.get("em_stability_window", &p->em.stability_window, error) &&
        src.get("em_delta_threshold", &p->em.delta_threshold, error) &&
        src.get("em_feature_resolution", &resolution, error) &&
        src.get("em_resolution_fraction", &p->em.resolution_fraction, error) &&
        src.get("covariance_type", &covariance_type, error)))
    return false;
  static constexpr core::EntropyMode kModes[] = {core::EntropyMode::Normalized, core::EntropyMode::Paper};
  static constexpr core::NewStateInit kInits[] = {core::NewStateInit::Combination, core::NewStateInit::Uniform,
                                                  core::NewStateInit::PoorlyRepresented};
  std::string problem = param_tables::fromString("entropy_mode", entropy_mode, kModes, true, &p->entropy_mode);
  if (problem.empty())
    problem = param_tables::fromString("new_state_init", new_state_init, kInits, true, &p->new_state_init);
  if (problem.empty()) problem = param_tables::sampleSizeFromString(sample_size, &p->sample_size);
  if (problem.empty()) problem = param_tables::covarianceTypeFromString(covariance_type, &p->em.covariance_type);
  if (problem.empty() && (store_capacity < 1 || min_observations < 0 || seed < 0))
    problem = "store_capacity must be >= 1, min_observations and seed >= 0";
  if (!problem.empty()) return param_tables::validated(src, problem, error);
  p->store_capacity = static_cast<std::size_t>(store_capacity);
  p->min_observations = static_cast<std::size_t>(min_observations);
  p->seed = static_cast<std::uint64_t>(seed);
  p->em.feature_resolution =
      Eigen::Map<const Eigen::VectorXd>(resolution.data(), static_cast<Eigen::Index>(resolution.size()));
  return param_tables::validated(src, p->em.validate(), error);
}

/// The mapper nodelet's parameters, with MapperNodeParams::validate().
template <class Source>
bool readParams(const Source& src, MapperNodeParams* p, std::string* error) {
  return readParams(src, &p->online.dynamic_em, error) && readParams(src, &p->online.transitions, error) &&
         src.get("max_gap", &p->online.max_gap, error) &&
         src.get("refit_period_observations", &p->refit_period_observations, error) &&
         src.get("refit_period", &p->refit_period, error) && src.get("refit_growth", &p->refit_growth, error) &&
         src.get("refit_max_interval", &p->refit_max_interval, error) && src.get("features", &p->features, error) &&
         src.get("feature_lower", &p->feature_lower, error) && src.get("feature_upper", &p->feature_upper, error) &&
         src.get("map_file", &p->map_file, error) && src.get("load_map_on_start", &p->load_map_on_start, error) &&
         src.get("save_map_on_shutdown", &p->save_map_on_shutdown, error) &&
         src.get("queue_size", &p->queue_size, error) && src.get("worker_policy", &p->worker.policy, error) &&
         src.get("worker_nice", &p->worker.nice, error) && param_tables::validated(src, p->validate(), error);
}

/// The localizer nodelet's parameters (HmmParams validated).
template <class Source>
bool readParams(const Source& src, LocalizerNodeParams* p, std::string* error) {
  return readParams(src, &p->hmm, error) && src.get("map_file", &p->map_file, error) &&
         src.get("publish_map", &p->publish_map, error) && src.get("queue_size", &p->queue_size, error) &&
         param_tables::validated(src, p->queue_size < 0 ? "queue_size must be >= 0" : "", error);
}

/// The features nodelet's parameters: `sensors` (required: a non-empty list of {name, type,
/// topic, timeout, ...}, see launch/config/features.yaml), features, window, min_count,
/// time_reset_threshold, base_frame, publish_on (resolved to the first sensor when not set),
/// publish_rate, min_publish_interval, sync_slop, sync_timeout. config->extractor.validate() (feature names against
/// sensors, window, min_count) is left to the caller: the FeatureExtractor makes it, and the
/// offline tool makes it after its command line has had its say.
template <class Source>
bool readParams(const Source& src, FeaturesConfig* config, std::string* error) {
  const Source sensors = src.member("sensors");
  if (sensors.size() == 0)
    return param_tables::fail("parameter " + sensors.where() +
                                  " must be a non-empty list of sensors {name, type, topic, ...} (see "
                                  "launch/config/features.yaml)",
                              error);
  core::FeatureExtractor::Params& ex = config->extractor;
  ex.sensors.clear();
  config->sources.clear();
  for (std::size_t k = 0; k < sensors.size(); ++k) {
    const Source v = sensors.element(k);
    if (!v.isDict()) return param_tables::fail(v.where() + " must be a dictionary", error);
    SensorInput in;
    core::SensorConfig sc;
    if (!param_tables::readSensor(v, &in, &sc, error)) return false;
    ex.sensors.push_back(sc);
    config->sources.push_back(in);
  }
  if (!(src.get("features", &ex.features, error) && src.get("window", &ex.window, error) &&
        src.get("min_count", &ex.min_count, error) &&
        src.get("time_reset_threshold", &ex.time_reset_threshold, error) &&
        src.get("base_frame", &config->base_frame, error) && src.get("publish_on", &config->publish_on, error) &&
        src.get("publish_rate", &config->publish_rate, error) &&
        src.get("min_publish_interval", &config->min_publish_interval, error) &&
        src.get("sync_slop", &config->sync.slop, error) && src.get("sync_timeout", &config->sync.wall_timeout, error)))
    return false;
  config->sync.time_reset_threshold = ex.time_reset_threshold;
  if (config->publish_on.empty()) config->publish_on = config->sources.front().name;
  bool known = false;
  for (const SensorInput& in : config->sources) known = known || in.name == config->publish_on;
  std::string problem;
  if (!known) problem = "publish_on names no configured sensor: " + config->publish_on;
  else if (config->base_frame.empty()) problem = "base_frame must be set (the frame of the sonar geometry)";
  else if (!(config->publish_rate == 0.0 || (config->publish_rate >= 1e-3 && std::isfinite(config->publish_rate))))
    problem = "publish_rate must be 0 (publish on publish_on's messages) or a finite rate of at least 0.001 Hz";
  else if (!(config->min_publish_interval >= 0.0) || !std::isfinite(config->min_publish_interval))
    problem = "min_publish_interval must be finite and >= 0";
  else if (!(config->sync.wall_timeout > 0.0)) problem = "sync_timeout must be > 0 s";
  else problem = config->sync.validate();
  return param_tables::validated(src, problem, error);
}

}  // namespace topo_em
