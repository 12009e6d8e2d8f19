#include "topo_em/ros/conversions.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <unordered_map>

#include <tf2/LinearMath/Transform.h>
#include <tf2/exceptions.h>

namespace topo_em {

ros::Time toRosTime(double seconds) {
  // ros::Time holds uint32 seconds; anything outside throws std::runtime_error.
  if (!std::isfinite(seconds) || seconds < 0.0 || seconds > 4294967295.0) return ros::Time(0);
  return ros::Time(seconds);
}

core::LaserScanView toScanView(const sensor_msgs::LaserScan& msg, core::ScanGeometryStatus* geometry) {
  *geometry = core::checkScanGeometry(msg.angle_min, msg.angle_max, msg.angle_increment, msg.ranges.size());
  core::LaserScanView view;
  view.angle_min = msg.angle_min;
  view.angle_increment = msg.angle_increment;
  view.range_min = msg.range_min;
  view.range_max = msg.range_max;
  view.ranges = msg.ranges.data();
  const bool contradictory = *geometry == core::ScanGeometryStatus::kInconsistentSize ||
                             *geometry == core::ScanGeometryStatus::kFieldOfViewTooLarge;
  view.size = contradictory ? 0 : msg.ranges.size();
  return view;
}

core::LaserFreeArea laserReading(const core::LaserFreeAreaCalculator& calc, const sensor_msgs::LaserScan& msg,
                                 core::ScanGeometryStatus* geometry) {
  const core::LaserFreeArea reading = calc.compute(toScanView(msg, geometry));
  if (*geometry == core::ScanGeometryStatus::kOk || *geometry == core::ScanGeometryStatus::kNegativeIncrement)
    *geometry = reading.geometry;
  return reading;
}

std::vector<core::Point2> toPoints(const sensor_msgs::PointCloud& msg) {
  std::vector<core::Point2> points;
  points.reserve(msg.points.size());
  for (const auto& p : msg.points) points.push_back({p.x, p.y});
  return points;
}

namespace {

// Bytes of a coordinate field; 0 for a type other than FLOAT32 / FLOAT64.
std::size_t coordinateSize(const sensor_msgs::PointField& f) {
  if (f.datatype == sensor_msgs::PointField::FLOAT32) return 4;
  if (f.datatype == sensor_msgs::PointField::FLOAT64) return 8;
  return 0;
}

// The coordinate at data[at], in the cloud's byte order; the caller checked the bounds.
double readCoordinate(const sensor_msgs::PointCloud2& msg, std::size_t at, const sensor_msgs::PointField& f) {
  unsigned char bytes[8] = {};  // size is 4 or 8 (coordinateSize); zeroed, so no byte is read unset
  const std::size_t size = coordinateSize(f);
  std::memcpy(bytes, msg.data.data() + at, size);
  const std::uint16_t one = 1;
  const bool host_big_endian = *reinterpret_cast<const unsigned char*>(&one) == 0;
  if (msg.is_bigendian != host_big_endian) std::reverse(bytes, bytes + size);
  if (size == 4) {
    float v;
    std::memcpy(&v, bytes, 4);
    return v;
  }
  double v;
  std::memcpy(&v, bytes, 8);
  return v;
}

}  // namespace

// Reads by index, not with PointCloud2ConstIterator: the iterator trusts the layout, and a
// cloud whose data size is not a multiple of point_step (or whose point_step is 0) makes it run
// past the end of the data, killing every nodelet of the manager.
std::vector<core::Point2> toPoints(const sensor_msgs::PointCloud2& msg, bool* malformed) {
  std::vector<core::Point2> points;
  if (malformed) *malformed = false;
  const std::size_t width = msg.width, height = msg.height, step = msg.point_step, row = msg.row_step;
  if (width * height == 0) return points;
  const sensor_msgs::PointField *fx = nullptr, *fy = nullptr;
  for (const auto& f : msg.fields) {
    if (f.name == "x") fx = &f;
    if (f.name == "y") fy = &f;
  }
  auto fits = [step](const sensor_msgs::PointField* f) {
    return f && coordinateSize(*f) > 0 && f->offset + coordinateSize(*f) <= step;
  };
  if (!fits(fx) || !fits(fy) || step * width > row || msg.data.size() != row * height) {
    if (malformed) *malformed = true;
    return points;
  }
  points.reserve(width * height);
  for (std::size_t r = 0; r < height; ++r) {
    for (std::size_t c = 0; c < width; ++c) {
      const std::size_t at = r * row + c * step;
      points.push_back({readCoordinate(msg, at + fx->offset, *fx), readCoordinate(msg, at + fy->offset, *fy)});
    }
  }
  return points;
}

void transformPoints(const geometry_msgs::Transform& transform, std::vector<core::Point2>* points) {
  tf2::Transform t;
  t.setOrigin(tf2::Vector3(transform.translation.x, transform.translation.y, transform.translation.z));
  t.setRotation(tf2::Quaternion(transform.rotation.x, transform.rotation.y, transform.rotation.z, transform.rotation.w));
  for (core::Point2& p : *points) {
    const tf2::Vector3 q = t * tf2::Vector3(p.x, p.y, 0.0);
    p.x = q.x();
    p.y = q.y();
  }
}

bool cloudToBase(const tf2::BufferCore& tf, const std::string& base_frame, const std_msgs::Header& header,
                 std::vector<core::Point2>* points, std::string* error) {
  if (header.frame_id.empty() || header.frame_id == base_frame) return true;
  try {
    transformPoints(tf.lookupTransform(base_frame, header.frame_id, header.stamp).transform, points);
  } catch (const tf2::TransformException& e) {
    if (error) *error = e.what();
    return false;
  }
  return true;
}

TopoMap toMsg(const core::TopoMap& map) {
  TopoMap msg;
  msg.header.stamp = toRosTime(map.stamp);
  msg.feature_names = map.feature_names;
  msg.feature_units = map.feature_units;
  const int m = map.numFeatures();
  msg.states.reserve(map.states.size());
  for (const core::MapState& s : map.states) {
    TopoState st;
    st.id = s.id;
    st.weight = s.weight;
    st.mean.assign(s.mean.data(), s.mean.data() + s.mean.size());
    st.covariance.resize(static_cast<std::size_t>(m) * m);
    for (int r = 0; r < s.covariance.rows(); ++r)
      for (int c = 0; c < s.covariance.cols(); ++c) st.covariance[r * m + c] = s.covariance(r, c);
    st.observation_count = s.observation_count;
    st.entropy = s.entropy;
    msg.states.push_back(std::move(st));
  }
  const Eigen::Index n = map.transitions.rows();
  msg.transitions.resize(static_cast<std::size_t>(n * map.transitions.cols()));
  for (Eigen::Index i = 0; i < n; ++i)
    for (Eigen::Index j = 0; j < map.transitions.cols(); ++j)
      msg.transitions[i * map.transitions.cols() + j] = map.transitions(i, j);
  const Eigen::Index nc = map.transition_counts.rows();
  msg.transition_counts.resize(static_cast<std::size_t>(nc * map.transition_counts.cols()));
  for (Eigen::Index i = 0; i < nc; ++i)
    for (Eigen::Index j = 0; j < map.transition_counts.cols(); ++j)
      msg.transition_counts[i * map.transition_counts.cols() + j] = map.transition_counts(i, j);
  for (const core::LineageEntry& e : map.lineage) {
    LineageEntry le;
    le.old_id = e.old_id;
    le.new_id = e.new_id;
    le.fraction = e.fraction;
    msg.lineage.push_back(le);
  }
  msg.observations_used = static_cast<uint32_t>(map.report.observations_used);
  msg.em_iterations = static_cast<uint32_t>(std::max(0, map.report.em_iterations));
  msg.log_likelihood = std::isfinite(map.report.log_likelihood) ? map.report.log_likelihood : 0.0;
  msg.delta = std::isfinite(map.report.delta) ? map.report.delta : 0.0;
  msg.converged = map.report.converged;
  msg.autocorrelation_time = std::isfinite(map.report.autocorrelation_time) ? map.report.autocorrelation_time : 1.0;
  msg.effective_observations = std::isfinite(map.report.effective_observations) ? map.report.effective_observations : 0.0;
  msg.entropy_mode = map.entropy_mode;
  msg.covariance_type = map.covariance_type;
  return msg;
}

bool fromMsg(const TopoMap& msg, core::TopoMap* map, std::string* error) {
  auto fail = [error](const std::string& what) {
    if (error) *error = what;
    return false;
  };
  core::TopoMap out;
  out.feature_names = msg.feature_names;
  out.feature_units = msg.feature_units;
  const std::size_t m = msg.feature_names.size();
  for (const TopoState& st : msg.states) {
    if (st.mean.size() != m || st.covariance.size() != m * m)
      return fail("state " + std::to_string(st.id) + " has " + std::to_string(st.mean.size()) + " mean and " +
                  std::to_string(st.covariance.size()) + " covariance values for " + std::to_string(m) + " features");
    core::MapState s;
    s.id = st.id;
    s.weight = st.weight;
    s.mean = Eigen::Map<const Eigen::VectorXd>(st.mean.data(), static_cast<Eigen::Index>(m));
    s.covariance = Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(
        st.covariance.data(), static_cast<Eigen::Index>(m), static_cast<Eigen::Index>(m));
    s.observation_count = st.observation_count;
    s.entropy = st.entropy;
    out.states.push_back(std::move(s));
  }
  const std::size_t n = msg.states.size();
  if (!msg.transitions.empty()) {
    if (msg.transitions.size() != n * n)
      return fail(std::to_string(msg.transitions.size()) + " transition values for " + std::to_string(n) + " states");
    out.transitions = Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(
        msg.transitions.data(), static_cast<Eigen::Index>(n), static_cast<Eigen::Index>(n));
  }
  if (!msg.transition_counts.empty()) {
    if (msg.transition_counts.size() != n * n)
      return fail(std::to_string(msg.transition_counts.size()) + " transition count values for " + std::to_string(n) +
                  " states");
    out.transition_counts = Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(
        msg.transition_counts.data(), static_cast<Eigen::Index>(n), static_cast<Eigen::Index>(n));
  }
  for (const LineageEntry& le : msg.lineage) out.lineage.push_back({le.old_id, le.new_id, le.fraction});
  out.report.observations_used = msg.observations_used;
  out.report.em_iterations = static_cast<int>(msg.em_iterations);
  out.report.log_likelihood = msg.log_likelihood;
  out.report.delta = msg.delta;
  out.report.converged = msg.converged;
  out.report.autocorrelation_time = msg.autocorrelation_time;
  out.report.effective_observations = msg.effective_observations;
  out.entropy_mode = msg.entropy_mode;
  // Empty: a message built without the field (its default) holds full covariances.
  out.covariance_type = msg.covariance_type.empty() ? std::string("full") : msg.covariance_type;
  out.stamp = msg.header.stamp.toSec();
  const std::string problem = out.validate();
  if (!problem.empty()) return fail(problem);
  *map = std::move(out);
  return true;
}

Observation toObservationMsg(const std_msgs::Header& header, const FeatureSet& features,
                             const Eigen::VectorXd& values) {
  auto finiteOr0 = [](const Eigen::VectorXd& v, std::size_t k) {
    const Eigen::Index i = static_cast<Eigen::Index>(k);
    return i < v.size() && std::isfinite(v[i]) ? v[i] : 0.0;
  };
  Observation msg;
  msg.header = header;
  msg.features.resize(features.size());
  for (std::size_t k = 0; k < features.size(); ++k) {
    Feature& f = msg.features[k];
    f.name = features.names[k];
    f.unit = k < features.units.size() ? features.units[k] : std::string();
    const Eigen::Index i = static_cast<Eigen::Index>(k);
    f.missing = !(i < values.size() && std::isfinite(values[i]));
    f.value = finiteOr0(values, k);
    f.lower = finiteOr0(features.lower, k);
    f.upper = finiteOr0(features.upper, k);
  }
  return msg;
}

FeatureSet featureSet(const Observation& msg) {
  FeatureSet set;
  const Eigen::Index m = static_cast<Eigen::Index>(msg.features.size());
  set.lower.resize(m);
  set.upper.resize(m);
  for (Eigen::Index k = 0; k < m; ++k) {
    const Feature& f = msg.features[static_cast<std::size_t>(k)];
    set.names.push_back(f.name);
    set.units.push_back(f.unit);
    set.lower[k] = f.lower;
    set.upper[k] = f.upper;
  }
  return set;
}

ObservationMatch observationToVector(const Observation& msg, const std::vector<std::string>& feature_names,
                                     Eigen::VectorXd* values) {
  ObservationMatch match;
  std::unordered_map<std::string, std::size_t> index;
  for (std::size_t k = 0; k < feature_names.size(); ++k) index.emplace(feature_names[k], k);
  values->setConstant(static_cast<Eigen::Index>(feature_names.size()), std::numeric_limits<double>::quiet_NaN());
  std::vector<bool> seen(feature_names.size(), false);
  for (const Feature& f : msg.features) {
    const auto it = index.find(f.name);
    if (it == index.end()) {
      match.unknown.push_back(f.name);
      continue;
    }
    seen[it->second] = true;
    if (f.missing) continue;
    if (!std::isfinite(f.value)) {
      ++match.non_finite;
      continue;
    }
    (*values)[static_cast<Eigen::Index>(it->second)] = f.value;
    ++match.observed;
  }
  for (bool s : seen) match.absent += s ? 0 : 1;
  return match;
}

State toStateMsg(const std_msgs::Header& header, const core::HmmUpdate& update, const core::HmmModel& model,
                 const ros::Time& map_stamp) {
  State msg;
  msg.header = header;
  msg.map_stamp = map_stamp;
  msg.observed_features = static_cast<uint32_t>(std::max(0, update.observed_features));
  msg.log_likelihood = std::isfinite(update.log_predictive) ? update.log_predictive : -std::numeric_limits<double>::max();
  if (update.belief.size() == 0 || update.belief.size() != model.numStates()) return msg;
  msg.state_ids = model.ids;
  msg.belief.assign(update.belief.data(), update.belief.data() + update.belief.size());
  msg.state_id = update.best_id;
  msg.probability = update.best_probability;
  return msg;
}

}  // namespace topo_em
