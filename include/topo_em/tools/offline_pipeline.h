// The offline tool's pipeline without ROS: per-reading free areas -> features (the features
// nodelet's FeatureExtractor) -> OnlineMapper with periodic refits (the mapper nodelet) -> a
// final refit -> the HMM over the whole sequence with the final map (the localizer nodelet's
// filter, or Viterbi). The ROS side (src/tools/offline.cpp) only turns bag messages into
// readings; CARMEN logs are fed from here. Eigen, STL, yaml-cpp (parameters) and topo_em_io.
//
// Parameters: one YAML file with the sections `features:`, `mapper:` and `localizer:`, each
// holding exactly the private parameters of that nodelet (the keys of launch/config/*.yaml),
// typed as rosparam types them (PyYAML's YAML 1.1 rules: `1` is an int, `1.0` a double,
// `1e-3` a string, `on` a bool), so a file the nodelet would refuse is refused here with the
// same message: each section is read by the nodelet's own reader (param_tables.h) into a
// default-constructed struct, so a key that is not set keeps its default. One check moves: the consistency of the
// features section's extractor parameters (feature names against sensors, window, min_count:
// FeatureExtractor::Params::validate()) is made when the OfflinePipeline is built, after the
// command line may have replaced the feature list or the window.
#pragma once

#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "topo_em/core/carmen.h"
#include "topo_em/core/dynamic_em.h"
#include "topo_em/core/features.h"
#include "topo_em/core/free_area.h"
#include "topo_em/core/hmm.h"
#include "topo_em/core/online_mapper.h"
#include "topo_em/param_tables.h"
#include "topo_em/core/topo_map.h"
#include "topo_em/io/carmen_file.h"

namespace topo_em {
namespace tools {

// ---------------------------------------------------------------------------------------------
// Parameters

// The nodelets' own parameter structs (param_tables.h), under the offline tool's names.
using SensorInputType = SensorInput::Type;
using SensorSource = SensorInput;         ///< one entry of features/sensors
using FeaturesSection = FeaturesConfig;   ///< the features nodelet's parameters
using MapperSection = MapperNodeParams;   ///< the mapper nodelet's; map_file, queue_size etc. are unused offline

struct PipelineConfig {
  /// Without a features section there are no sensor inputs (bags then cannot be read) and the
  /// extractor keeps FeaturesConfig's defaults: the core's sensors, the shipped features
  /// (CARMEN logs need only those; configureForCarmen() adds the sources).
  bool has_features_section = false;
  FeaturesSection features;
  MapperSection mapper;
  core::HmmParams localizer;
  /// The re-fit schedule is the mapper section's (refit_period_observations, refit_period,
  /// refit_growth, refit_max_interval: core::RefitSchedule, the nodelet's code), so a mapper
  /// file gives the live schedule exactly; `offline --refit-growth` replaces refit_growth.
  /// Offline only: after the last observation one more re-fit, searched, makes the map of the
  /// whole recording (`offline --no-final-refit`: none, the map is the last scheduled re-fit's,
  /// what the mapper nodelet holds at the end of the same recording).
  bool final_refit = true;
};

enum class ConfigSection { kFeatures, kMapper, kLocalizer };
const char* toString(ConfigSection section);  ///< "features", "mapper", "localizer"

/// Parses the offline parameter file (sections features:, mapper:, localizer:; a missing
/// section keeps its defaults; an unknown top-level key is an error, since it is most likely
/// a nodelet file passed where the combined file was expected). False with *error naming the
/// parameter; keys the nodelets do not read are listed in *warnings. *config is untouched on error.
bool parsePipelineConfig(const std::string& yaml_text, PipelineConfig* config, std::string* error,
                         std::vector<std::string>* warnings = nullptr);

/// Parses one nodelet's private parameters (a launch/config/<section>.yaml file, keys at top
/// level) into that section of *config, replacing it.
bool parseConfigSection(ConfigSection section, const std::string& yaml_text, PipelineConfig* config,
                        std::string* error, std::vector<std::string>* warnings = nullptr);

/// Whole file into *text; false with *error when it cannot be read.
bool readTextFile(const std::string& path, std::string* text, std::string* error);

// ---------------------------------------------------------------------------------------------
// Sonar rings published as one sensor_msgs/Range per transducer

// core::RangeSweepAssembler (core/free_area.h), as the features nodelet groups them.
using core::RangeSweep;
using core::RangeSweepAssembler;

// ---------------------------------------------------------------------------------------------
// The pipeline

/// One observation o_t as the features nodelet would publish it.
struct ObservationRecord {
  double stamp = 0.0;      ///< pipeline clock [s] (for CARMEN logs: the scan index)
  Eigen::VectorXd values;  ///< the mapped features (featureNames() order) [feature units], NaN = missing
};

/// The localizer's answer for one observation.
struct StateEstimate {
  int state_index = -1;         ///< index in the final map's states
  std::uint32_t state_id = 0;   ///< TopoMap state id
  /// Filter: P(s_t = state | o_1..o_t). Viterbi: the smoothed P(s_t = state | o_1..o_T) of the
  /// Viterbi state (forward-backward) [1].
  double posterior = 0.0;
  core::HmmUpdateStatus status = core::HmmUpdateStatus::kUpdated;  ///< filter only
};

struct PipelineCounters {
  std::size_t readings = 0;           ///< addReading() calls
  std::size_t readings_ignored = 0;   ///< duplicate / out-of-order / bad stamp / unknown sensor
  /// Readings of a sensor no selected feature uses (core::neededSensors: the features nodelet
  /// does not subscribe to it): dropped, as if never read.
  std::size_t readings_unused = 0;
  std::size_t time_resets = 0;        ///< feature windows cleared because time went back
  std::size_t observations = 0;
  std::size_t complete_observations = 0;  ///< every mapped feature present
  std::size_t empty_observations = 0;     ///< every mapped feature missing
  std::size_t refits = 0;                 ///< periodic refits, plus the final one
  std::size_t refits_skipped = 0;         ///< due re-fits left out (mapper refit_growth / refit_max_interval)
  std::size_t refits_not_fitted = 0;      ///< refits that did not fit (too few observations)
  std::size_t refits_unconverged = 0;     ///< hit the outer cap or EM did not converge
  double refit_wall_ms = 0.0;             ///< wall time spent in refits [ms]
  std::size_t localizer_resets = 0;       ///< filter resets because the stamp went back
  std::size_t unlikely_steps = 0;         ///< filter steps where every emission underflowed
};

struct PipelineResult {
  bool ok = false;
  std::string error;                 ///< why not ok (no map could be fitted, HMM error)
  core::TopoMap map;                 ///< the final map, with transitions
  core::FitResult final_fit;
  std::vector<StateEstimate> states;  ///< one per observation, in order
  double log_likelihood = 0.0;  ///< filter: sum of log p(o_t | o_1..t-1); Viterbi: log p of the path [nats]
};

/// Not thread-safe. Feed readings in time order, then call finish() once.
class OfflinePipeline {
 public:
  /// Validates everything the three nodelets validate at start-up (extractor params, mapper
  /// params with the extractor's feature bounds, mapper features present in the extractor's,
  /// HMM params). ok() says whether it did; an invalid pipeline ignores readings.
  explicit OfflinePipeline(PipelineConfig config);

  bool ok() const { return error_.empty(); }
  const std::string& error() const { return error_; }
  const PipelineConfig& config() const { return config_; }

  /// The mapped features, in map order, with units and bounds.
  const std::vector<std::string>& featureNames() const { return mapped_.names; }
  const std::vector<std::string>& featureUnits() const { return mapped_.units; }
  const Eigen::VectorXd& featureLower() const { return mapped_.lower; }
  const Eigen::VectorXd& featureUpper() const { return mapped_.upper; }
  /// Index of a sensor source by name, or -1.
  int sourceIndex(const std::string& name) const;
  /// The sources the features nodelet would read (core::neededSensors with publish_on, or none
  /// with publish_rate > 0): the bag and CARMEN readers skip the others; addReading() drops
  /// their readings. Empty for an invalid pipeline.
  const core::NeededSensors& neededSensors() const { return needed_; }

  /// What one addReading() did.
  struct ReadingResult {
    core::AddStatus status = core::AddStatus::kUnknownSensor;
    bool emitted = false;  ///< an observation was emitted (it is observations().back())
  };
  /// One reading of source `source` (index into config().features.sources, or into the
  /// extractor's sensors when there is no features section) at `stamp` [s]. Emits an
  /// observation when the source is publish_on and publish_rate is 0, as the nodelet does,
  /// feeds it to the mapper and refits when one is due. may_emit false: a late reading (see
  /// core::StampSync), which the nodelet feeds to the windows without an observation of its own.
  /// A source no selected feature uses: dropped (kUnusedSensor, counters().readings_unused);
  /// publish_on without features of its own: its stamp only (FeatureExtractor::addStamp).
  ReadingResult addReading(std::size_t source, double stamp, const core::FreeAreaReading& reading,
                           bool may_emit = true);

  /// publish_rate > 0: the clock reached `now` [s]; emits one observation (at the newest
  /// reading's stamp, as the nodelet's timer does) per period elapsed since the first call.
  /// Returns how many were emitted. Does nothing when publish_rate is 0.
  std::size_t advanceClock(double now);

  /// Final refit, then the localizer over every observation with the final map.
  PipelineResult finish(bool viterbi);

  /// Localisation only: no mapping while reading (call before the first reading; the mapper
  /// then gets no observation and never refits), for localize().
  void disableMapping() { mapping_ = false; }
  bool mapping() const { return mapping_; }
  /// Instead of finish(): the localizer over every observation with a given map (e.g. one
  /// saved by an earlier run), as the localizer nodelet runs on a map_file. The map's features
  /// must be the pipeline's (io::checkCompatible() says so by name); error otherwise. result.map
  /// is `map`, final_fit is empty.
  PipelineResult localize(const core::TopoMap& map, bool viterbi);

  const std::vector<ObservationRecord>& observations() const { return observations_; }
  const PipelineCounters& counters() const { return counters_; }
  const core::FeatureExtractor& extractor() const { return *extractor_; }
  const core::OnlineMapper& mapper() const { return *mapper_; }

 private:
  std::string setUp();  ///< "" or why the configuration is unusable
  void emit(double stamp);
  void refit();
  void runLocalizer(bool viterbi, PipelineResult* result);  ///< fills states from result->map

  bool mapping_ = true;
  PipelineConfig config_;
  std::string error_;
  std::unique_ptr<core::FeatureExtractor> extractor_;
  std::unique_ptr<core::OnlineMapper> mapper_;
  core::FeatureSet mapped_;  // the mapper's features (selection_ picks them from the extractor's)
  std::vector<int> selection_;  ///< extractor feature index of each mapped feature
  std::size_t publish_on_ = 0;
  core::NeededSensors needed_;  // the sources read (core::neededSensors)
  core::StampDecimator decimator_;  // features.min_publish_interval
  double newest_ = 0.0;
  bool have_newest_ = false;
  double next_tick_ = 0.0;
  bool clock_started_ = false;
  core::RefitSchedule schedule_;  // the mapper nodelet's
  std::vector<ObservationRecord> observations_;
  PipelineCounters counters_;
};

// ---------------------------------------------------------------------------------------------
// CARMEN logs

/// How a CARMEN log is run. These logs keep only scans at key positions (every ~1 m or ~0.5
/// rad, 1-20 s apart), so a time window would hold a varying, often tiny, number of scans: the
/// pipeline clock is the scan index instead (scan k has stamp k), so the features window,
/// min_count, the mapper's max_gap and refit_period count scans. Real timestamps are kept
/// for the outputs.
struct CarmenOptions {
  double window_scans = 5.0;  ///< features window [scans]: the statistics of the last 5 scans
  int min_count = 3;          ///< usable scans the window needs [scans]
  /// Features to compute; empty = the configured features of the first laser sensor (the
  /// features section's, else the shipped defaults::features()), else, when that names none,
  /// defaults::features() of that laser (these logs have no sonar, so the sonar features would
  /// always be missing).
  std::vector<std::string> features;
};

/// Applies CarmenOptions to a configuration: the extractor's window and min_count (in scans),
/// its feature list, and a laser (and sonar, when configured) sensor when the file had no
/// features section. publish_on becomes the laser; publish_rate is ignored (one observation per
/// scan). Returns "" or what is wrong (no laser sensor configured).
std::string configureForCarmen(const CarmenOptions& options, PipelineConfig* config);

struct CarmenScanInfo {
  double timestamp = 0.0;   ///< the scan's stamp after io::repairCarmenStamps [s]
  core::CarmenPose pose;    ///< the scan's pose (corrected pose in a corrected log)
  bool usable = false;      ///< the free area could be computed (enough valid beams)
};

struct CarmenFeedReport {
  std::string laser_tag;              ///< "FLASER" or "ROBOTLASER1": the front laser used
  std::vector<CarmenScanInfo> scans;  ///< one per front-laser scan = one per observation
  double range_max = 0.0;             ///< where no-return beams were counted [m]
  std::size_t other_lasers_ignored = 0;  ///< rear lasers, and ROBOTLASER1 when FLASER is present
  std::size_t sonar_readings = 0;        ///< SONAR records fed
  std::size_t sonar_ignored = 0;         ///< SONAR records without a configured sonar sensor
  std::size_t sonar_unused = 0;          ///< SONAR records of a sonar no selected feature uses: not fed
  io::CarmenStampReport stamps;          ///< what io::repairCarmenStamps did to the log's stamps
};

/// Feeds every front-laser scan of the log (FLASER if the log has any, else ROBOTLASER1; index
/// = 0-based order among them) and every SONAR record (at its timestamp mapped onto the scan
/// clock by linear interpolation) to the pipeline, which must be built from a configuration
/// passed through configureForCarmen(). A scan's range_max (beyond it: no return, counted at
/// the laser sensor's max_range cap) is the log's PARAM robot_front_laser_max, else the cap,
/// else CARMEN's FLASER default of 80 m (ROBOTLASER records carry their own); range_min is 0.
/// progress(done, total) is called now and then. False with *error when the log has no
/// front-laser scan.
bool feedCarmenLog(const io::CarmenLog& log, OfflinePipeline* pipeline, CarmenFeedReport* report, std::string* error,
                   const std::function<void(std::size_t, std::size_t)>& progress = {});

// ---------------------------------------------------------------------------------------------
// Output files

/// `index,stamp,state_id,posterior`, one row per observation. stamps: one per observation [s].
bool writeStatesCsv(const std::string& path, const std::vector<double>& stamps, const std::vector<StateEstimate>& states,
                    std::string* error);
/// `index,stamp,<feature names>`, one row per observation; a missing value is an empty field.
bool writeFeaturesCsv(const std::string& path, const std::vector<std::string>& names, const std::vector<double>& stamps,
                      const std::vector<ObservationRecord>& observations, std::string* error);

/// Reference labels from a CSV with a header naming (at least) the columns `scan_index` and
/// `label`, any order, other columns ignored. Rows with an index < `size` fill *labels (sized
/// `size`, "" = unlabelled); *outside counts rows with an index beyond it. False with *error for
/// a missing column, a malformed index, or a repeated index.
bool readLabelsCsv(const std::string& path, std::size_t size, std::vector<std::string>* labels, std::size_t* outside,
                   std::string* error);

}  // namespace tools
}  // namespace topo_em
