#include "topo_em/core/carmen.h"

#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <sstream>

namespace topo_em {
namespace core {

namespace {

constexpr double kPi = 3.14159265358979323846;
// No CARMEN message comes near this; a larger count is a corrupt line, not a big scan.
constexpr long kMaxCount = 100000;

std::vector<std::string> tokenize(const std::string& line) {
  std::vector<std::string> tokens;
  std::istringstream in(line);
  std::string t;
  while (in >> t) tokens.push_back(t);
  return tokens;
}

// strtod accepts "nan" and "inf": a log never means them, so they are malformed here.
bool toDouble(const std::string& s, double* v) {
  if (s.empty()) return false;
  char* end = nullptr;
  const double d = std::strtod(s.c_str(), &end);
  // Not errno: ERANGE also flags underflow to a finite subnormal, which real logs contain
  // (corrupted ODOM stamps like 9.53e-312); overflow shows as HUGE_VAL, caught by isfinite.
  if (end != s.c_str() + s.size() || !std::isfinite(d)) return false;
  *v = d;
  return true;
}

bool toCount(const std::string& s, long* v) {
  if (s.empty()) return false;
  char* end = nullptr;
  errno = 0;
  const long n = std::strtol(s.c_str(), &end, 10);
  if (end != s.c_str() + s.size() || errno == ERANGE) return false;
  *v = n;
  return true;
}

bool isNumber(const std::string& s) {
  double d;
  return toDouble(s, &d);
}

// Walks the tokens of one message, remembering the first problem.
class Reader {
 public:
  Reader(const std::vector<std::string>& t, const std::string& tag) : t_(t), tag_(tag) {}

  double number(const char* field) {
    double v = 0.0;
    if (!ok()) return v;
    if (pos_ >= t_.size()) {
      fail(std::string("missing ") + field);
    } else if (!toDouble(t_[pos_], &v)) {
      fail(std::string(field) + " is not a finite number: '" + t_[pos_] + "' (token " + std::to_string(pos_) + ")");
    }
    ++pos_;
    return v;
  }

  int integer(const char* field) {
    long v = 0;
    if (!ok()) return 0;
    if (pos_ >= t_.size()) {
      fail(std::string("missing ") + field);
    } else if (!toCount(t_[pos_], &v) || v < -kMaxCount || v > kMaxCount) {
      fail(std::string(field) + " is not an integer: '" + t_[pos_] + "' (token " + std::to_string(pos_) + ")");
    }
    ++pos_;
    return static_cast<int>(v);
  }

  std::size_t count(const char* field) {
    const int n = integer(field);
    if (ok() && n < 0) fail(std::string(field) + " is negative: " + std::to_string(n));
    return ok() ? static_cast<std::size_t>(n) : 0;
  }

  std::string word(const char* field) {
    if (!ok()) return "";
    if (pos_ >= t_.size()) {
      fail(std::string("missing ") + field);
      return "";
    }
    return t_[pos_++];
  }

  void numbers(std::size_t n, const char* field, std::vector<double>* out) {
    out->resize(n);
    for (std::size_t k = 0; k < n && ok(); ++k) (*out)[k] = number(field);
  }

  CarmenPose pose(const char* field) {
    CarmenPose p;
    p.x = number(field);
    p.y = number(field);
    p.theta = number(field);
    return p;
  }

  // The token count must be exactly `expected`: checked before parsing so that a truncated
  // or padded line says so instead of reporting a confusing field.
  bool expectTotal(std::size_t expected, const std::string& what) {
    if (!ok()) return false;
    if (t_.size() != expected) {
      fail("expected " + std::to_string(expected) + " tokens" + what + ", got " + std::to_string(t_.size()));
    }
    return ok();
  }

  void fail(const std::string& why) {
    if (error_.empty()) error_ = tag_ + ": " + why;
  }
  bool ok() const { return error_.empty(); }
  const std::string& error() const { return error_; }
  std::size_t position() const { return pos_; }
  void seek(std::size_t p) { pos_ = p; }
  std::size_t size() const { return t_.size(); }

 private:
  const std::vector<std::string>& t_;
  std::string tag_;
  std::size_t pos_ = 1;
  std::string error_;
};

CarmenParseResult failure(const std::string& why) {
  CarmenParseResult r;
  r.ok = false;
  r.error = why;
  return r;
}

template <typename T>
CarmenParseResult success(T&& record) {
  CarmenParseResult r;
  r.ok = true;
  r.record = std::forward<T>(record);
  return r;
}

// The trailer every record ends with ("timestamp host logger_timestamp"), then the record, or
// the first error the reader met in it.
template <class Record>
CarmenParseResult finish(Reader* r, Record* record) {
  record->timestamp = r->number("timestamp");
  record->host = r->word("host");
  r->number("logger_timestamp");
  if (!r->ok()) return failure(r->error());
  return success(std::move(*record));
}

CarmenParseResult parseParam(const std::vector<std::string>& t) {
  // Written as "PARAM name value ipc_ts host logger_ts" by the CARMEN logger and as
  // "PARAM name value host ts" in older logs; a value may have several tokens.
  const std::size_t n = t.size();
  std::size_t value_end;  // one past the last value token
  if (n >= 6 && isNumber(t[n - 3]) && !isNumber(t[n - 2]) && isNumber(t[n - 1])) {
    value_end = n - 3;
  } else if (n >= 5 && !isNumber(t[n - 2]) && isNumber(t[n - 1])) {
    value_end = n - 2;
  } else if (n == 3) {
    value_end = 3;
  } else {
    return failure("PARAM: expected 'PARAM name value [ipc_timestamp] host timestamp', got " + std::to_string(n) +
                   " tokens");
  }
  if (value_end < 3) return failure("PARAM: no value");
  CarmenParam p;
  p.name = t[1];
  for (std::size_t k = 2; k < value_end; ++k) p.value += (k > 2 ? " " : "") + t[k];
  return success(std::move(p));
}

CarmenParseResult parseOdom(const std::vector<std::string>& t) {
  Reader r(t, "ODOM");
  if (!r.expectTotal(10, " (ODOM x y theta tv rv accel ts host logger_ts)")) return failure(r.error());
  CarmenOdom o;
  o.pose = r.pose("pose");
  o.tv = r.number("tv");
  o.rv = r.number("rv");
  o.accel = r.number("accel");
  return finish(&r, &o);
}

CarmenParseResult parseFlaser(const std::vector<std::string>& t) {
  Reader r(t, t[0]);
  CarmenLaser l;
  l.tag = t[0];
  const std::size_t n = r.count("num_readings");
  if (!r.expectTotal(2 + n + 9, " for " + std::to_string(n) + " readings")) return failure(r.error());
  r.numbers(n, "range", &l.ranges);
  l.pose = r.pose("pose");
  l.odom_pose = r.pose("odom pose");
  return finish(&r, &l);
}

CarmenParseResult parseRobotLaser(const std::vector<std::string>& t) {
  Reader r(t, t[0]);
  CarmenLaser l;
  l.tag = t[0];
  l.has_config = true;
  l.laser_type = r.integer("laser_type");
  l.start_angle = r.number("start_angle");
  l.field_of_view = r.number("field_of_view");
  l.angular_resolution = r.number("angular_resolution");
  l.maximum_range = r.number("maximum_range");
  l.accuracy = r.number("accuracy");
  l.remission_mode = r.integer("remission_mode");
  const std::size_t n = r.count("num_readings");
  if (!r.ok()) return failure(r.error());
  // The remission count sits after the ranges: check it exists before reading it.
  const std::size_t rem_at = 9 + n;
  if (rem_at >= r.size()) return failure(t[0] + ": line ends before num_remissions (" + std::to_string(n) + " readings)");
  r.numbers(n, "range", &l.ranges);
  const std::size_t m = r.count("num_remissions");
  if (!r.expectTotal(rem_at + 1 + m + 6 + 5 + 3,
                     " for " + std::to_string(n) + " readings and " + std::to_string(m) + " remissions")) {
    return failure(r.error());
  }
  r.numbers(m, "remission", &l.remissions);
  l.pose = r.pose("laser_pose");
  l.odom_pose = r.pose("robot_pose");
  l.tv = r.number("laser_tv");
  l.rv = r.number("laser_rv");
  l.forward_safety_dist = r.number("forward_safety_dist");
  l.side_safety_dist = r.number("side_safety_dist");
  l.turn_axis = r.number("turn_axis");
  return finish(&r, &l);
}

CarmenParseResult parseSonar(const std::vector<std::string>& t) {
  Reader r(t, "SONAR");
  CarmenSonar s;
  s.cone_angle = r.number("cone_angle");
  const std::size_t n = r.count("num_sonars");
  if (!r.expectTotal(3 + 4 * n + 3, " for " + std::to_string(n) + " sonars")) return failure(r.error());
  r.numbers(n, "range", &s.ranges);
  s.offsets.resize(n);
  for (std::size_t k = 0; k < n && r.ok(); ++k) s.offsets[k] = r.pose("sonar offset");
  return finish(&r, &s);
}

}  // namespace

CarmenParseResult parseCarmenLine(const std::string& line) {
  const std::vector<std::string> t = tokenize(line);
  if (t.empty() || t[0][0] == '#') return success(CarmenIgnored{""});
  const std::string& tag = t[0];
  if (tag == "PARAM") return parseParam(t);
  if (tag == "ODOM") return parseOdom(t);
  if (tag == "FLASER" || tag == "RLASER") return parseFlaser(t);
  if (tag == "ROBOTLASER1" || tag == "ROBOTLASER2") return parseRobotLaser(t);
  if (tag == "SONAR") return parseSonar(t);
  return success(CarmenIgnored{tag});
}

CarmenScanGeometry carmenScanGeometry(const CarmenLaser& laser) {
  CarmenScanGeometry g;
  if (laser.has_config) {
    g.angle_min = laser.start_angle;
    g.angle_increment = laser.angular_resolution;
    return g;
  }
  // carmen_laser_guess_angle_increment(): SICK LMS modes.
  const std::size_t n = laser.ranges.size();
  g.angle_min = -0.5 * kPi;
  if (n == 180 || n == 181) {
    g.angle_increment = kPi / 180.0;
  } else if (n == 360 || n == 361) {
    g.angle_increment = kPi / 360.0;
  } else {
    g.angle_increment = n > 1 ? kPi / static_cast<double>(n - 1) : kPi;
  }
  return g;
}

void toScanView(const CarmenLaser& laser, double range_min, double default_range_max, CarmenScan* scan) {
  scan->ranges.assign(laser.ranges.begin(), laser.ranges.end());
  const CarmenScanGeometry g = carmenScanGeometry(laser);
  scan->view.angle_min = g.angle_min;
  scan->view.angle_increment = g.angle_increment;
  scan->view.range_min = range_min;
  scan->view.range_max = laser.has_config && laser.maximum_range > 0.0 ? laser.maximum_range : default_range_max;
  scan->view.ranges = scan->ranges.data();
  scan->view.size = scan->ranges.size();
}

std::vector<SonarTransducer> carmenSonarRing(const CarmenSonar& sonar, double min_range, double max_range) {
  std::vector<SonarTransducer> ring;
  ring.reserve(sonar.offsets.size());
  for (const CarmenPose& p : sonar.offsets) {
    SonarTransducer t;
    t.x = p.x;
    t.y = p.y;
    t.yaw = p.theta;
    t.aperture = sonar.cone_angle;
    t.min_range = min_range;
    t.max_range = max_range;
    ring.push_back(t);
  }
  return ring;
}

}  // namespace core
}  // namespace topo_em
