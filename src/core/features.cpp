#include "topo_em/core/features.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace topo_em {
namespace core {

namespace {

// Per-reading scalars of FreeAreaReading the windows track.
enum Scalar : int {
  kArea = 0,
  kRangeMean,
  kRangeStd,
  kMaxRangeRatio,
  kCompactness,
  kDiscontinuityRatio,
  kPerimeter,
  kJumpMean,
  kJumpStd,
  kCappedRatio,
  kElongation,        // shape: NaN (left out of the window) when !shape_defined
  kCentroidDistance,  // shape
  kNumScalars
};

double scalarOf(const FreeAreaReading& r, int scalar) {
  switch (scalar) {
    case kArea: return r.area;
    case kRangeMean: return r.range_mean;
    case kRangeStd: return r.range_std;
    case kMaxRangeRatio: return r.max_range_ratio;
    case kCompactness: return r.compactness;
    case kDiscontinuityRatio: return r.discontinuity_ratio;
    case kPerimeter: return r.perimeter;
    case kJumpMean: return r.jump_mean;
    case kJumpStd: return r.jump_std;
    case kCappedRatio: return r.capped_ratio;
    case kElongation: return r.shape_defined ? r.elongation : std::numeric_limits<double>::quiet_NaN();
    case kCentroidDistance: return r.shape_defined ? r.centroid_distance : std::numeric_limits<double>::quiet_NaN();
    default: return 0.0;
  }
}

enum Statistic : int { kMean = 0, kVariance = 1 };

// Upper bound of a feature from the sensor's limits.
enum class Bound { kArea, kAreaVariance, kRange, kHalfRange, kUnit, kPerimeter };

struct KeyDefinition {
  const char* key;
  const char* unit;
  int scalar;
  int statistic;
  bool laser;
  bool sonar;
  Bound bound;
  const char* description;
};

// The registry. Order here is the order availableKeys() reports.
const KeyDefinition kKeys[] = {
    {"area_mean", "m^2", kArea, kMean, true, true, Bound::kArea,
     "window mean of the free area (paper, section 4)"},
    {"area_variance", "m^4", kArea, kVariance, true, true, Bound::kAreaVariance,
     "window population variance of the free area (paper, section 4)"},
    {"range_mean", "m", kRangeMean, kMean, true, true, Bound::kRange,
     "window mean of each reading's mean range (no return at max range)"},
    {"range_std", "m", kRangeStd, kMean, true, true, Bound::kHalfRange,
     "window mean of each reading's range standard deviation"},
    {"max_range_ratio", "1", kMaxRangeRatio, kMean, true, true, Bound::kUnit,
     "window mean of the share of readings without a return"},
    {"compactness", "1", kCompactness, kMean, true, true, Bound::kUnit,
     "window mean of 4 pi area / perimeter^2 of the free region (1 = disc)"},
    {"discontinuity_ratio", "1", kDiscontinuityRatio, kMean, true, false, Bound::kUnit,
     "window mean of the share of neighbouring beams whose ranges jump (sharpness)"},
    {"perimeter", "m", kPerimeter, kMean, true, false, Bound::kPerimeter,
     "window mean of the free polygon's perimeter"},
    {"elongation", "1", kElongation, kMean, true, false, Bound::kUnit,
     "window mean of 1 - sqrt(lambda_min / lambda_max) of the free polygon's second moments (0 = disc)"},
    {"centroid_distance", "m", kCentroidDistance, kMean, true, false, Bound::kRange,
     "window mean of the distance of the free polygon's centroid from the sensor"},
    {"jump_mean", "m", kJumpMean, kMean, true, false, Bound::kRange,
     "window mean of each scan's mean |r_i - r_i+1| between neighbouring beams"},
    {"jump_std", "m", kJumpStd, kMean, true, false, Bound::kHalfRange,
     "window mean of each scan's standard deviation of |r_i - r_i+1|"},
    {"capped_ratio", "1", kCappedRatio, kMean, true, false, Bound::kUnit,
     "window mean of the share of beams at the place cap (no return, or at or beyond place_range)"},
};

const KeyDefinition* findKey(const std::string& key, SensorKind kind) {
  for (const KeyDefinition& d : kKeys) {
    if (key == d.key && (kind == SensorKind::kLaser ? d.laser : d.sonar)) return &d;
  }
  return nullptr;
}

// The boundary of the sector a laser's free polygon is inscribed in [m]: the field of view
// fov = 2 max_area / max_range^2 (laserMaxFreeArea), arc fov r plus the two radii of an open fan.
double sectorPerimeter(const SensorConfig& s) {
  constexpr double kTwoPi = 6.283185307179586;
  const double r = s.max_range;
  const double fov = std::min(kTwoPi, 2.0 * s.max_area / (r * r));
  return fov * r + (fov < kTwoPi * (1.0 - 1e-9) ? 2.0 * r : 0.0);
}

// The perimeter of a polygon inscribed in a sector has no bound without the beam count (a
// jagged scan, neighbours alternating near and far, adds up to one range per beam), so its
// feature bound is nominal: this many sector boundaries. The largest single scan of the 11
// CARMEN logs of ../shared/data, at place caps 10, 20, 30 m and none, is 12.1 of them (csail,
// 10 m); a window mean is at most its largest scan.
constexpr double kPerimeterBoundFactor = 16.0;

double upperBound(Bound b, const SensorConfig& s) {
  switch (b) {
    case Bound::kArea: return s.max_area;
    case Bound::kAreaVariance: return 0.25 * s.max_area * s.max_area;  // Popoviciu
    case Bound::kRange: return s.max_range;
    case Bound::kHalfRange: return 0.5 * s.max_range;
    case Bound::kUnit: return 1.0;
    case Bound::kPerimeter: return kPerimeterBoundFactor * sectorPerimeter(s);
  }
  return 0.0;
}

struct Resolved {
  int sensor = -1;
  const KeyDefinition* def = nullptr;
};

// Every (sensor, key) pair whose name is `feature`. Sensor names may be prefixes of each other
// ("laser", "laser_rear"), so all sensors are tried and the caller insists on exactly one.
std::vector<Resolved> resolve(const std::string& feature, const std::vector<SensorConfig>& sensors) {
  std::vector<Resolved> out;
  for (std::size_t i = 0; i < sensors.size(); ++i) {
    const std::string prefix = sensors[i].name + "_";
    if (feature.size() <= prefix.size() || feature.compare(0, prefix.size(), prefix) != 0) continue;
    const KeyDefinition* d = findKey(feature.substr(prefix.size()), sensors[i].kind);
    if (d) out.push_back({static_cast<int>(i), d});
  }
  return out;
}

bool positiveFinite(double v) { return v > 0.0 && std::isfinite(v); }

}  // namespace

// ---- WindowedStatistic ---------------------------------------------------------------------

std::string WindowedStatistic::Params::validate() const {
  if (!positiveFinite(window)) return "window must be > 0 s";
  if (min_count < 1) return "min_count must be >= 1";
  return "";
}

WindowedStatistic::AddResult WindowedStatistic::add(double stamp, double value) {
  if (!std::isfinite(stamp) || !std::isfinite(value)) return AddResult::kRejected;
  AddResult result = AddResult::kAdded;
  if (!samples_.empty()) {
    const double newest = samples_.back().first;
    if (stamp == newest) return AddResult::kDuplicate;
    if (stamp < newest) {
      samples_.clear();
      result = AddResult::kReset;
    }
  }
  samples_.emplace_back(stamp, value);
  const double oldest_kept = stamp - params_.window;
  while (!samples_.empty() && samples_.front().first <= oldest_kept) samples_.pop_front();
  return result;
}

WindowedStatistic::Moments WindowedStatistic::moments(double now) const {
  Moments m;
  const double from = now - params_.window;
  double sum = 0.0;
  for (const auto& s : samples_) {
    if (s.first > from && s.first <= now) {
      sum += s.second;
      ++m.count;
    }
  }
  if (m.count == 0) return m;
  m.mean = sum / static_cast<double>(m.count);
  double ss = 0.0;
  for (const auto& s : samples_) {
    if (s.first > from && s.first <= now) ss += (s.second - m.mean) * (s.second - m.mean);
  }
  m.variance = ss / static_cast<double>(m.count);
  return m;
}

// ---- names ---------------------------------------------------------------------------------

const char* toString(SensorKind kind) { return kind == SensorKind::kLaser ? "laser" : "sonar"; }

const char* toString(SensorStatus status) {
  switch (status) {
    case SensorStatus::kOk: return "ok";
    case SensorStatus::kNeverSeen: return "never_seen";
    case SensorStatus::kTimedOut: return "timed_out";
    case SensorStatus::kUnusable: return "unusable";
    case SensorStatus::kTooFewSamples: return "too_few_samples";
  }
  return "unknown";
}

const char* toString(AddStatus status) {
  switch (status) {
    case AddStatus::kAdded: return "added";
    case AddStatus::kUnusable: return "unusable";
    case AddStatus::kTimeReset: return "time_reset";
    case AddStatus::kDuplicate: return "duplicate_stamp";
    case AddStatus::kOutOfOrder: return "out_of_order_stamp";
    case AddStatus::kBadStamp: return "bad_stamp";
    case AddStatus::kUnknownSensor: return "unknown_sensor";
    case AddStatus::kWrongKind: return "wrong_sensor_kind";
    case AddStatus::kUnusedSensor: return "unused_sensor";
  }
  return "unknown";
}

const char* toString(SensorUse use) {
  switch (use) {
    case SensorUse::kUnused: return "unused";
    case SensorUse::kTrigger: return "trigger";
    case SensorUse::kFeatures: return "features";
  }
  return "unknown";
}

NeededSensors neededSensors(const FeatureExtractor::Params& params, const std::string& publish_on) {
  const std::size_t m = params.sensors.size();
  NeededSensors n;
  n.use.assign(m, SensorUse::kUnused);
  for (const std::string& feature : params.features) {
    const std::vector<Resolved> r = resolve(feature, params.sensors);
    if (r.size() == 1) n.use[static_cast<std::size_t>(r.front().sensor)] = SensorUse::kFeatures;
  }
  // One pass: publish_on without features of its own is a trigger; the needed ones get slots.
  n.slot.assign(m, -1);
  std::size_t publish_slot = m;  // none yet
  for (std::size_t k = 0; k < m; ++k) {
    const bool publishes = !publish_on.empty() && params.sensors[k].name == publish_on;
    if (publishes && n.use[k] == SensorUse::kUnused) n.use[k] = SensorUse::kTrigger;
    if (n.use[k] == SensorUse::kUnused) continue;
    if (publishes) publish_slot = n.sensor.size();
    n.slot[k] = static_cast<int>(n.sensor.size());
    n.sensor.push_back(k);
  }
  n.publish_slot = publish_slot < m ? publish_slot : n.sensor.size();
  return n;
}

bool Observation::allMissing() const {
  return std::all_of(missing.begin(), missing.end(), [](bool m) { return m; });
}

// ---- FeatureExtractor ----------------------------------------------------------------------

std::string FeatureExtractor::Params::validate() const {
  if (sensors.empty()) return "no sensors configured";
  for (std::size_t i = 0; i < sensors.size(); ++i) {
    const SensorConfig& s = sensors[i];
    if (s.name.empty()) return "sensor " + std::to_string(i) + " has an empty name";
    for (std::size_t j = 0; j < i; ++j) {
      if (sensors[j].name == s.name) return "duplicate sensor name '" + s.name + "'";
    }
    if (!positiveFinite(s.timeout)) return "sensor '" + s.name + "': timeout must be > 0 s";
    if (!positiveFinite(s.max_range)) return "sensor '" + s.name + "': max_range must be > 0 m";
    if (!positiveFinite(s.max_area)) return "sensor '" + s.name + "': max_area must be > 0 m^2";
  }
  if (features.empty()) return "no features enabled";
  for (std::size_t f = 0; f < features.size(); ++f) {
    for (std::size_t g = 0; g < f; ++g) {
      if (features[g] == features[f]) return "duplicate feature '" + features[f] + "'";
    }
    const std::vector<Resolved> r = resolve(features[f], sensors);
    if (r.size() > 1) return "feature '" + features[f] + "' is ambiguous between sensors";
    if (r.empty()) {
      std::string keys;
      for (const KeyDefinition& d : kKeys) keys += std::string(keys.empty() ? "" : ", ") + d.key;
      return "unknown feature '" + features[f] + "': expected <sensor>_<key> with a configured sensor and key in {" +
             keys + "} (discontinuity_ratio and the keys after it: lasers only)";
    }
  }
  if (!positiveFinite(window)) return "window must be > 0 s";
  if (min_count < 1) return "min_count must be >= 1";
  if (!(time_reset_threshold >= 0.0) || !std::isfinite(time_reset_threshold)) {
    return "time_reset_threshold must be >= 0 s";
  }
  return "";
}

FeatureExtractor::FeatureExtractor(const Params& params) : params_(params) {
  error_ = params_.validate();
  ok_ = error_.empty();
  counters_.sensors.assign(params_.sensors.size(), SensorCounters());
  state_.assign(params_.sensors.size(), SensorState());
  if (!ok_) return;

  WindowedStatistic::Params wp;
  wp.window = params_.window;
  wp.min_count = params_.min_count;
  for (SensorState& st : state_) st.readings = WindowedStatistic(wp);
  for (const std::string& name : params_.features) {
    const Resolved r = resolve(name, params_.sensors).front();
    const SensorConfig& s = params_.sensors[r.sensor];
    SensorState& st = state_[r.sensor];
    auto it = std::find(st.scalars.begin(), st.scalars.end(), r.def->scalar);
    int window = static_cast<int>(it - st.scalars.begin());
    if (it == st.scalars.end()) {
      st.scalars.push_back(r.def->scalar);
      st.windows.emplace_back(wp);
    }
    FeatureInfo info;
    info.name = name;
    info.unit = r.def->unit;
    info.sensor = s.name;
    info.key = r.def->key;
    info.description = r.def->description;
    info.lower = 0.0;
    info.upper = upperBound(r.def->bound, s);
    features_.push_back(info);
    bindings_.push_back({r.sensor, window, r.def->statistic});
  }
}

FeatureExtractor::FeatureExtractor() : FeatureExtractor(Params()) {}

std::vector<std::string> FeatureExtractor::availableKeys(SensorKind kind) {
  std::vector<std::string> keys;
  for (const KeyDefinition& d : kKeys) {
    if (kind == SensorKind::kLaser ? d.laser : d.sonar) keys.push_back(d.key);
  }
  return keys;
}

std::vector<std::string> FeatureExtractor::featureNames() const {
  std::vector<std::string> names;
  for (const FeatureInfo& f : features_) names.push_back(f.name);
  return names;
}

std::vector<std::string> FeatureExtractor::featureUnits() const {
  std::vector<std::string> units;
  for (const FeatureInfo& f : features_) units.push_back(f.unit);
  return units;
}

std::pair<Eigen::VectorXd, Eigen::VectorXd> FeatureExtractor::featureBounds() const {
  Eigen::VectorXd lo(features_.size()), hi(features_.size());
  for (std::size_t f = 0; f < features_.size(); ++f) {
    lo[static_cast<Eigen::Index>(f)] = features_[f].lower;
    hi[static_cast<Eigen::Index>(f)] = features_[f].upper;
  }
  return {lo, hi};
}

FeatureSet FeatureExtractor::featureSet() const {
  const auto bounds = featureBounds();
  return FeatureSet{featureNames(), featureUnits(), bounds.first, bounds.second};
}

std::string selectFeatures(const FeatureSet& available, const std::vector<std::string>& wanted,
                           const std::vector<double>& lower, const std::vector<double>& upper,
                           FeatureSet* selected, std::vector<int>* indices) {
  const std::vector<std::string>& names = wanted.empty() ? available.names : wanted;
  const auto m = static_cast<Eigen::Index>(names.size());
  if (m == 0) return "the observations carry no features";
  if ((!lower.empty() && lower.size() != names.size()) || (!upper.empty() && upper.size() != names.size()))
    return "feature_lower/feature_upper must have " + std::to_string(m) + " values, one per feature";
  FeatureSet out;
  out.lower.resize(m);
  out.upper.resize(m);
  if (indices) indices->clear();
  for (Eigen::Index k = 0; k < m; ++k) {
    const std::string& name = names[static_cast<std::size_t>(k)];
    // Features are matched by name (an Observation's, a map's): a repeated one would be one
    // column offline and another missing live.
    if (std::find(out.names.begin(), out.names.end(), name) != out.names.end())
      return "feature '" + name + "' is configured twice";
    const auto it = std::find(available.names.begin(), available.names.end(), name);
    if (it == available.names.end()) return "configured feature '" + name + "' is not in the observations";
    const auto i = static_cast<Eigen::Index>(it - available.names.begin());
    out.names.push_back(name);
    out.units.push_back(available.units[static_cast<std::size_t>(i)]);
    out.lower[k] = lower.empty() ? available.lower[i] : lower[static_cast<std::size_t>(k)];
    out.upper[k] = upper.empty() ? available.upper[i] : upper[static_cast<std::size_t>(k)];
    if (indices) indices->push_back(static_cast<int>(i));
  }
  *selected = std::move(out);
  return "";
}

int FeatureExtractor::sensorIndex(const std::string& name) const {
  for (std::size_t i = 0; i < params_.sensors.size(); ++i) {
    if (params_.sensors[i].name == name) return static_cast<int>(i);
  }
  return -1;
}

AddStatus FeatureExtractor::addLaser(const std::string& sensor, double stamp, const LaserFreeArea& reading) {
  return add(sensorIndex(sensor), SensorKind::kLaser, stamp, &reading);
}

AddStatus FeatureExtractor::addSonar(const std::string& sensor, double stamp, const SonarFreeArea& reading) {
  return add(sensorIndex(sensor), SensorKind::kSonar, stamp, &reading);
}

AddStatus FeatureExtractor::addStamp(const std::string& sensor, double stamp) {
  const int i = sensorIndex(sensor);
  return add(i, i < 0 ? SensorKind::kLaser : params_.sensors[static_cast<std::size_t>(i)].kind, stamp, nullptr);
}

AddStatus FeatureExtractor::addMessage(std::size_t sensor, double stamp, const FreeAreaReading& reading) {
  if (sensor >= params_.sensors.size()) return add(-1, SensorKind::kLaser, stamp, nullptr);
  return add(static_cast<int>(sensor), params_.sensors[sensor].kind, stamp,
             state_[sensor].scalars.empty() ? nullptr : &reading);
}

AddStatus FeatureExtractor::add(int i, SensorKind kind, double stamp, const FreeAreaReading* reading) {
  if (i < 0) {
    ++counters_.unknown_sensor;
    return AddStatus::kUnknownSensor;
  }
  SensorCounters& c = counters_.sensors[i];
  ++c.messages;
  // A stamp alone is for a sensor without features: one with features needs its readings.
  if (params_.sensors[i].kind != kind || (!reading && !state_[i].scalars.empty())) {
    ++c.wrong_kind;
    return AddStatus::kWrongKind;
  }
  if (!std::isfinite(stamp)) {
    ++c.bad_stamp;
    return AddStatus::kBadStamp;
  }
  AddStatus status = AddStatus::kAdded;
  if (state_[i].seen) {
    const double last = state_[i].last_stamp;
    if (stamp == last) {
      ++c.duplicate;
      return AddStatus::kDuplicate;
    }
    if (stamp < last) {
      if (last - stamp <= params_.time_reset_threshold) {
        ++c.out_of_order;
        return AddStatus::kOutOfOrder;
      }
      // Time went back (bag loop, simulator restart): every window is from another timeline.
      reset();
      ++c.time_resets;
      ++counters_.time_resets;
      status = AddStatus::kTimeReset;
    }
  }
  SensorState& st = state_[i];
  st.seen = true;
  st.last_stamp = stamp;
  if (!reading) {  // addStamp(): no reading to judge; the sensor reports, so its status is ok
    st.last_usable = true;
    st.last_usable_stamp = stamp;
    st.readings.add(stamp, 0.0);
    return status;
  }
  c.ranges += reading->counts;
  st.last_usable = reading->usable;
  if (!reading->usable) {
    ++c.unusable;
    return status == AddStatus::kTimeReset ? status : AddStatus::kUnusable;
  }
  ++c.usable;
  st.last_usable_stamp = stamp;
  st.readings.add(stamp, 0.0);
  if (kind == SensorKind::kLaser && !reading->shape_defined) ++c.shape_undefined;
  for (std::size_t w = 0; w < st.windows.size(); ++w) {
    // An undefined scalar (the shape of a polygon without area) is NaN: not in its window.
    const double v = scalarOf(*reading, st.scalars[w]);
    if (std::isfinite(v)) st.windows[w].add(stamp, v);
  }
  return status;
}

Observation FeatureExtractor::observe(double stamp) const {
  Observation obs;
  obs.stamp = stamp;
  obs.names = featureNames();
  obs.units = featureUnits();
  const Eigen::Index m = static_cast<Eigen::Index>(features_.size());
  obs.values = Eigen::VectorXd::Constant(m, std::numeric_limits<double>::quiet_NaN());
  obs.missing.assign(features_.size(), true);
  obs.sensor_status.assign(params_.sensors.size(), SensorStatus::kNeverSeen);
  obs.newest_reading_stamp = -std::numeric_limits<double>::infinity();

  for (std::size_t i = 0; i < params_.sensors.size(); ++i) {
    const SensorState& st = state_[i];
    SensorStatus s;
    if (!st.seen) {
      s = SensorStatus::kNeverSeen;
    } else if (!std::isfinite(stamp) || stamp - st.last_stamp > params_.sensors[i].timeout) {
      s = SensorStatus::kTimedOut;
    } else if (!st.last_usable) {
      s = SensorStatus::kUnusable;
    } else if (!st.readings.ready(stamp)) {
      s = SensorStatus::kTooFewSamples;
    } else {
      s = SensorStatus::kOk;
    }
    obs.sensor_status[i] = s;
  }

  for (std::size_t f = 0; f < features_.size(); ++f) {
    const Binding& b = bindings_[f];
    if (obs.sensor_status[b.sensor] != SensorStatus::kOk) continue;
    const SensorState& st = state_[b.sensor];
    const WindowedStatistic::Moments mo = st.windows[b.window].moments(stamp);
    // A window that left undefined readings out (shape keys) may hold fewer than the sensor's.
    if (mo.count < static_cast<std::size_t>(params_.min_count)) continue;
    const double v = b.statistic == kMean ? mo.mean : mo.variance;
    if (!std::isfinite(v)) continue;  // cannot happen with finite readings; stay missing rather than NaN-poison
    obs.values[static_cast<Eigen::Index>(f)] = v;
    obs.missing[f] = false;
    obs.newest_reading_stamp = std::max(obs.newest_reading_stamp, std::min(stamp, st.last_usable_stamp));
  }
  if (!std::isfinite(obs.newest_reading_stamp)) obs.newest_reading_stamp = stamp;
  return obs;
}

void FeatureExtractor::reset() {
  for (SensorState& st : state_) {
    st.seen = false;
    st.last_stamp = 0.0;
    st.last_usable = false;
    st.last_usable_stamp = 0.0;
    for (WindowedStatistic& w : st.windows) w.clear();
    st.readings.clear();
  }
}

}  // namespace core
}  // namespace topo_em
