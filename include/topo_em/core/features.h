// Observations o_t (paper section 3) from per-reading free areas: time-windowed statistics per
// sensor, a registry of named features switched on by parameter, and missing values for
// silent or unusable sensors. Eigen + STL only.
//
// The paper's 4-vector (section 4) is the default feature list:
//   [laser_area_mean, laser_area_variance, sonar_area_mean, sonar_area_variance].
#pragma once

#include <cstddef>
#include <deque>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include "topo_em/core/free_area.h"

namespace topo_em {
namespace core {

/// Mean and population variance (divide by n: defined for one sample, the maximum-likelihood
/// estimate the Gaussian states are fitted with) of the samples in the window
/// (now - window, now]. Evaluated by two passes over the window on each query, so there is
/// no drift from running sums. Samples must come in increasing stamp order.
class WindowedStatistic {
 public:
  struct Params {
    double window = 2.0;  ///< window length [s]
    int min_count = 3;    ///< fewer samples in the window: not ready
    std::string validate() const;
  };

  enum class AddResult {
    kAdded,
    kReset,      ///< stamp earlier than the newest sample: the window was cleared, then the sample added
    kDuplicate,  ///< same stamp as the newest sample: ignored
    kRejected,   ///< non-finite stamp or value: ignored
  };

  struct Moments {
    std::size_t count = 0;
    double mean = 0.0;      ///< [value units]
    double variance = 0.0;  ///< population variance [value units^2]
  };

  WindowedStatistic() = default;
  explicit WindowedStatistic(const Params& params) : params_(params) {}

  AddResult add(double stamp, double value);
  /// Samples with stamp in (now - window, now]. Samples older than newest - window are
  /// discarded on add(), so a query before the newest sample sees only (newest - window, now].
  Moments moments(double now) const;
  bool ready(double now) const { return moments(now).count >= static_cast<std::size_t>(params_.min_count); }
  void clear() { samples_.clear(); }
  std::size_t size() const { return samples_.size(); }
  const Params& params() const { return params_; }

 private:
  Params params_;
  std::deque<std::pair<double, double>> samples_;  ///< (stamp [s], value), increasing stamps
};

enum class SensorKind { kLaser, kSonar };
const char* toString(SensorKind kind);  ///< "laser", "sonar"

/// One range sensor feeding the extractor.
struct SensorConfig {
  std::string name;                   ///< prefix of its feature names, e.g. "laser" -> "laser_area_mean"
  SensorKind kind = SensorKind::kLaser;
  double timeout = 1.0;               ///< no message for longer than this: features missing [s]
  double max_range = 0.0;             ///< longest range its features can hold [m] (feature bounds):
                                      ///< a laser's place cap when one is set (place_range)
  double max_area = 0.0;              ///< largest free area it can report [m^2] (feature bounds):
                                      ///< laserMaxFreeArea() (at the place cap) or
                                      ///< SonarFreeAreaCalculator::maxArea()
};

/// One feature v_j: a windowed statistic of one per-reading scalar of one sensor.
struct FeatureInfo {
  std::string name;         ///< "<sensor>_<key>", e.g. "laser_area_mean"
  std::string unit;         ///< "m^2", "m^4", "m", "1"
  std::string sensor;       ///< SensorConfig::name
  std::string key;          ///< registry key, e.g. "area_mean"
  std::string description;  ///< one line, for READMEs and --help
  double lower = 0.0;       ///< physical lower bound [unit]
  double upper = 0.0;       ///< physical upper bound [unit], from the sensor's max_range/max_area
};

/// Why a sensor's features are (not) missing in an observation.
enum class SensorStatus {
  kOk,
  kNeverSeen,       ///< no message yet (or none since the last reset)
  kTimedOut,        ///< newest message older than the sensor's timeout
  kUnusable,        ///< newest reading unusable (too few valid beams/echoes): no stale values
  kTooFewSamples,   ///< fewer than min_count usable readings in the window
};
const char* toString(SensorStatus status);  ///< "ok", "never_seen", "timed_out", "unusable", "too_few_samples"

/// What happened to one add*() call.
enum class AddStatus {
  kAdded,          ///< usable reading, in the window
  kUnusable,       ///< stored as the newest message, not in the window: features missing
  kTimeReset,      ///< stamp jumped back by more than time_reset_threshold: every window was
                   ///< cleared (rosbag loop, sim time restart), then the reading taken
  kDuplicate,      ///< same stamp as this sensor's newest: ignored
  kOutOfOrder,     ///< earlier than this sensor's newest, by less than the reset threshold: ignored
  kBadStamp,       ///< NaN/Inf stamp: ignored
  kUnknownSensor,  ///< no sensor of that name: ignored
  kWrongKind,      ///< e.g. addSonar() for a laser, addStamp() for a sensor with features: ignored
  /// A sensor no selected feature uses and that triggers no publication (SensorUse::kUnused):
  /// never returned by the extractor; the callers that apply neededSensors() (OfflinePipeline)
  /// say so for a reading they drop.
  kUnusedSensor,
};
const char* toString(AddStatus status);

/// Counters of one sensor since construction (never reset, for /diagnostics).
struct SensorCounters {
  std::size_t messages = 0;     ///< add*() calls for this sensor
  std::size_t usable = 0;
  std::size_t unusable = 0;
  std::size_t duplicate = 0;
  std::size_t out_of_order = 0;
  std::size_t bad_stamp = 0;
  std::size_t wrong_kind = 0;
  std::size_t time_resets = 0;  ///< resets this sensor's stamps triggered
  /// Usable laser readings whose free polygon had no area (FreeAreaReading::shape_defined
  /// false): left out of the elongation and centroid_distance windows.
  std::size_t shape_undefined = 0;
  RangeCounts ranges;           ///< summed over the accepted readings
};

struct ExtractorCounters {
  std::vector<SensorCounters> sensors;  ///< aligned with Params::sensors
  std::size_t unknown_sensor = 0;
  std::size_t time_resets = 0;          ///< total resets (any sensor)
};

/// One observation o_t: values in featureNames() order, NaN = missing (the paper's empty set).
struct Observation {
  double stamp = 0.0;                      ///< the query stamp (sensor time) [s]
  std::vector<std::string> names;          ///< M feature names
  std::vector<std::string> units;          ///< M units
  Eigen::VectorXd values;                  ///< M values [units]; NaN exactly where missing
  std::vector<bool> missing;               ///< M flags
  std::vector<SensorStatus> sensor_status;  ///< per Params::sensors entry
  /// Sensor stamp of the newest usable reading that entered a non-missing feature, or the
  /// query stamp when nothing is observed [s] (the Observation message's header stamp).
  double newest_reading_stamp = 0.0;
  bool allMissing() const;
};

/// Named features with their units and physical bounds, in observation order.
struct FeatureSet {
  std::vector<std::string> names;
  std::vector<std::string> units;
  Eigen::VectorXd lower;  ///< [unit], size M
  Eigen::VectorXd upper;  ///< [unit], size M
  std::size_t size() const { return names.size(); }
};

/// The features a mapper maps, from those the observations carry (`available`): `wanted` in
/// its order (all of `available` when empty) with their units and bounds, the bounds replaced by
/// `lower` / `upper` where given (one value per mapped feature). indices (may be null): the
/// position of each in `available`. "" or what is wrong (*selected is then unspecified).
std::string selectFeatures(const FeatureSet& available, const std::vector<std::string>& wanted,
                           const std::vector<double>& lower, const std::vector<double>& upper,
                           FeatureSet* selected, std::vector<int>* indices = nullptr);

/// What a pipeline does with a configured sensor (neededSensors()).
enum class SensorUse {
  kUnused,    ///< no selected feature uses it, and it triggers no publication: not subscribed, not read
  kTrigger,   ///< publish_on, but no selected feature uses it: its messages' stamps only (stamp
              ///< order, publication; FeatureExtractor::addStamp), no free area computed
  kFeatures,  ///< at least one selected feature uses it: every reading, free area and all
};
const char* toString(SensorUse use);  ///< "unused", "trigger", "features"

/// The sensors a pipeline needs (SensorUse other than kUnused), numbered 0 .. count - 1 in
/// configuration order: the sensor indices of a core::StampSync over the needed sensors only,
/// so that a reading never waits for a sensor whose readings change no feature.
struct NeededSensors {
  std::vector<SensorUse> use;        ///< per configured sensor (Params::sensors)
  std::vector<int> slot;             ///< per configured sensor: its index among the needed ones, -1 when unused
  std::vector<std::size_t> sensor;   ///< per needed sensor (slot): its index in Params::sensors
  /// The slot of publish_on; sensor.size() (no slot) when observations come from a timer.
  std::size_t publish_slot = 0;
  std::size_t count() const { return sensor.size(); }
  bool needed(std::size_t k) const { return k < use.size() && use[k] != SensorUse::kUnused; }
};

/// Registry + windows: turns per-reading free areas into observations.
///
/// Registry keys (feature name = "<sensor>_<key>"), each the window statistic of a per-reading
/// scalar of FreeAreaReading:
///   area_mean [m^2], area_variance [m^4]        mean / population variance of `area` (paper)
///   range_mean [m]                               window mean of the reading's mean range
///   range_std [m]                                window mean of the reading's range std
///   max_range_ratio [1]                          window mean of the share of no-return readings
///   compactness [1]                              window mean of 4 pi area / perimeter^2
///   discontinuity_ratio [1] (laser only)         window mean of the share of range jumps
///                                                ("environment sharpness")
/// Scan geometry, lasers only (Mozos et al. 2005; FreeAreaReading, LaserFreeAreaCalculator):
///   perimeter [m]                                window mean of the free polygon's perimeter
///   elongation [1]                               window mean of 1 - sqrt(lambda_min / lambda_max)
///                                                of the polygon's second central moments: 0 disc
///                                                or square, 1 - b / a an a x b rectangle
///   centroid_distance [m]                        window mean of the polygon centroid's distance
///                                                from the sensor
///   jump_mean [m], jump_std [m]                  window means of each scan's mean and std of
///                                                |r_i - r_i+1| between neighbouring used beams
///   capped_ratio [1]                             window mean of the share of beams at the place
///                                                cap (= max_range_ratio without a place cap)
/// Every range-derived laser scalar uses the ranges capped at the sensor's place cap
/// (LaserFreeAreaCalculator::Params::place_range) when one is set.
/// Bounds: area in [0, max_area], its variance in [0, max_area^2 / 4] (Popoviciu), range_mean,
/// centroid_distance and jump_mean in [0, max_range], range_std and jump_std in
/// [0, max_range / 2], ratios, compactness and elongation in [0, 1], perimeter in [0, 16 x the
/// boundary of the sector of max_area] (nominal: a jagged polygon can exceed any bound free of the
/// beam count; the real logs' largest scan is 12.1 x; values within 10 spans beyond stay usable,
/// em.h). max_range / max_area are the
/// place cap's when one is set.
/// A reading whose polygon has no area (shape_defined false) is left out of the elongation and
/// centroid_distance windows and counted (SensorCounters::shape_undefined); a feature whose own
/// window holds fewer than min_count readings is missing.
class FeatureExtractor {
 public:
  struct Params {
    std::vector<SensorConfig> sensors = {
        // SICK LMS over 180 degrees, 80 m (the paper's robot).
        {"laser", SensorKind::kLaser, 1.0, 80.0, 10053.096491487338},  // 0.5 * 80^2 * pi
        // A 5 m sonar ring of radius <= 0.5 m: the union is inside a disc of radius 5.5 m.
        {"sonar", SensorKind::kSonar, 1.0, 5.0, 95.033177771091246},  // pi * 5.5^2
    };
    std::vector<std::string> features = {"laser_area_mean", "laser_area_variance",
                                         "sonar_area_mean", "sonar_area_variance"};
    double window = 2.0;                 ///< statistics window [s]
    int min_count = 3;                   ///< usable readings a window needs [1]
    /// A stamp earlier than the sensor's newest by more than this resets every window (rosbag
    /// loop, /clock restart); by less (but > 0) the message is dropped as out of order [s].
    double time_reset_threshold = 0.5;
    /// "" when consistent: unique non-empty sensor names, timeout/max_range/max_area > 0,
    /// window > 0, min_count >= 1, every feature name resolving to exactly one (sensor, key)
    /// pair of the right kind, no duplicate features.
    std::string validate() const;
  };

  /// params must validate(); otherwise the extractor has no features and ok() is false.
  explicit FeatureExtractor(const Params& params);
  FeatureExtractor();  ///< default Params: the paper's 4 features
  bool ok() const { return ok_; }
  const std::string& error() const { return error_; }
  const Params& params() const { return params_; }

  /// Registry keys available for a sensor kind, in a stable order.
  static std::vector<std::string> availableKeys(SensorKind kind);

  const std::vector<FeatureInfo>& features() const { return features_; }
  std::vector<std::string> featureNames() const;
  std::vector<std::string> featureUnits() const;
  /// (lower, upper) per feature, in featureNames() order.
  std::pair<Eigen::VectorXd, Eigen::VectorXd> featureBounds() const;
  /// Names, units and bounds together.
  FeatureSet featureSet() const;
  int numFeatures() const { return static_cast<int>(features_.size()); }
  /// Index of a sensor in params().sensors, or -1.
  int sensorIndex(const std::string& name) const;

  /// stamp: the sensor's message stamp [s].
  AddStatus addLaser(const std::string& sensor, double stamp, const LaserFreeArea& reading);
  AddStatus addSonar(const std::string& sensor, double stamp, const SonarFreeArea& reading);
  /// A message of a sensor none of the features uses (SensorUse::kTrigger: the publish_on
  /// sensor of a configuration whose features are another sensor's), stamp only: stamps
  /// checked as add*() does (duplicate, out of order, bad, time reset: every window reset), the
  /// message counted (not as usable or unusable: there is no reading to judge), its status that
  /// of a sensor whose every reading is usable. kWrongKind for a sensor a feature uses (it needs
  /// its readings).
  AddStatus addStamp(const std::string& sensor, double stamp);
  /// A message of params().sensors[sensor] (by index: kUnknownSensor when out of range), taken as
  /// that sensor's configuration says: a sensor with features of its own takes `reading` (as
  /// addLaser / addSonar, by its kind); one without takes the stamp only (as addStamp: `reading`
  /// is not looked at, and may be empty). The features nodelet and the offline tool feed every
  /// message through here, so that they cannot disagree on which call a sensor gets.
  AddStatus addMessage(std::size_t sensor, double stamp, const FreeAreaReading& reading);

  /// The observation at `stamp` [s] (sensor time; normally the newest sensor stamp).
  Observation observe(double stamp) const;

  /// Clears every window and sensor state (counters are kept).
  void reset();
  const ExtractorCounters& counters() const { return counters_; }

 private:
  struct SensorState {
    bool seen = false;
    double last_stamp = 0.0;         ///< newest accepted message [s]
    bool last_usable = false;
    double last_usable_stamp = 0.0;  ///< [s]
    WindowedStatistic readings;              ///< every usable reading (value 0): min_count gate
    std::vector<WindowedStatistic> windows;  ///< one per scalar, see scalars
    std::vector<int> scalars;                ///< per-reading scalar ids this sensor needs
  };

  /// Sensor i (index into params_.sensors; -1: unknown, counted); reading null: addStamp().
  AddStatus add(int i, SensorKind kind, double stamp, const FreeAreaReading* r);

  Params params_;
  bool ok_ = false;
  std::string error_;
  std::vector<FeatureInfo> features_;
  /// Per feature: (sensor index, index into that sensor's windows, statistic: 0 mean, 1 variance).
  struct Binding {
    int sensor = 0;
    int window = 0;
    int statistic = 0;
  };
  std::vector<Binding> bindings_;
  std::vector<SensorState> state_;
  ExtractorCounters counters_;
};

/// Which configured sensors the features nodelet and the offline tool need: those with at least
/// one of params.features (kFeatures), and the sensor named publish_on (its messages make the
/// observations: kTrigger when no feature uses it). publish_on "" = observations at a timer
/// (publish_rate > 0): no trigger. A feature name that resolves to no single (sensor, key) pair is
/// skipped (validate() says what is wrong with it).
NeededSensors neededSensors(const FeatureExtractor::Params& params, const std::string& publish_on);

/// Thins the messages an observation is published on (publish_on) to at most about one per
/// `interval` of sensor time, whatever the sensor's rate: a stamp passes when it is at least
/// 0.9 interval after the last one that passed (the 10 % slack lets every message of a sensor
/// running at 1/interval through despite stamp jitter; a 40 Hz laser at 0.1 s passes every
/// fourth scan), and after time went back (a bag loop starts over). interval <= 0: every stamp.
/// Inline: bench/bench_pipeline.cpp predicts with it which scans get an Observation.
class StampDecimator {
 public:
  explicit StampDecimator(double interval = 0.0) : interval_(interval) {}
  double interval() const { return interval_; }
  bool pass(double stamp) {
    if (!(interval_ > 0.0)) return true;
    if (have_last_ && stamp >= last_ && stamp - last_ < 0.9 * interval_) return false;
    have_last_ = true;
    last_ = stamp;
    return true;
  }
  void reset() { have_last_ = false; }

 private:
  double interval_;
  bool have_last_ = false;
  double last_ = 0.0;
};

}  // namespace core
}  // namespace topo_em
