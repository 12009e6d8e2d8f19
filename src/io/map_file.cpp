#include "topo_em/io/map_file.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cctype>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <sstream>
#include <stdexcept>

#include <yaml-cpp/yaml.h>

#include "topo_em/core/graph_edges.h"

namespace topo_em {
namespace io {

namespace {

constexpr const char* kFormatName = "topo_em_map";
// A map of hundreds of states is well under 1 MiB; the cap stops a wrong path (/dev/zero, a
// rosbag) from being read whole.
constexpr std::size_t kMaxFileBytes = 64u << 20;
// Relative asymmetry accepted in a covariance: a file written by saveMap() is exactly symmetric
// when the map was; this only tolerates hand-edited or foreign files rounded to fewer digits.
constexpr double kSymmetryTolerance = 1e-9;

// std::to_chars without a format writes the shortest text that reads back as the same double
// (at most max_digits10 = 17 significant digits), and glibc's strtod rounds correctly, so
// text -> double gives back the same bits, -0.0 and subnormals included; 0.1 stays "0.1".
std::string formatDouble(double v) {
  char buf[32];
  const std::to_chars_result r = std::to_chars(buf, buf + sizeof(buf), v);
  return std::string(buf, r.ptr);
}

// Strict UTF-8 (no overlong forms, no surrogates, nothing above U+10FFFF). YAML text is Unicode:
// yaml-cpp reads other bytes as they are but its emitter writes U+FFFD for them, so a name that
// is not UTF-8 would not survive a save/load round trip.
bool isUtf8(const std::string& s) {
  const auto* p = reinterpret_cast<const unsigned char*>(s.data());
  const std::size_t n = s.size();
  std::size_t k = 0;
  while (k < n) {
    const unsigned char c = p[k];
    std::size_t extra;
    unsigned char lo = 0x80, hi = 0xBF;  // allowed range of the first continuation byte
    if (c < 0x80) {
      ++k;
      continue;
    } else if (c >= 0xC2 && c <= 0xDF) {
      extra = 1;
    } else if (c >= 0xE0 && c <= 0xEF) {
      extra = 2;
      if (c == 0xE0) lo = 0xA0;  // overlong
      if (c == 0xED) hi = 0x9F;  // surrogates
    } else if (c >= 0xF0 && c <= 0xF4) {
      extra = 3;
      if (c == 0xF0) lo = 0x90;  // overlong
      if (c == 0xF4) hi = 0x8F;  // above U+10FFFF
    } else {
      return false;
    }
    if (k + extra >= n) return false;  // truncated sequence
    if (p[k + 1] < lo || p[k + 1] > hi) return false;
    for (std::size_t e = 2; e <= extra; ++e)
      if (p[k + e] < 0x80 || p[k + e] > 0xBF) return false;
    k += extra + 1;
  }
  return true;
}

void setError(std::string* error, const std::string& msg) {
  if (error) *error = msg;
}

// Thrown only inside mapFromYaml(), which turns it into the error string.
struct FormatError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

[[noreturn]] void fail(const std::string& where, const std::string& what) {
  throw FormatError(where + ": " + what);
}

std::string joinPath(const std::string& where, const char* key) { return where + "." + key; }

// Reads the fields of one document. Every scalar read costs one unit of a budget sized from the
// text: YAML aliases can make a short text stand for a huge tree (and a matrix of any declared
// size), which would otherwise cost time and memory out of all proportion to the input.
class Parser {
 public:
  explicit Parser(std::size_t text_size) : budget_(text_size + 1024) {}

  YAML::Node field(const YAML::Node& parent, const char* key, const std::string& where) const {
    if (!parent.IsMap()) fail(where, "expected a mapping");
    YAML::Node n = parent[key];
    if (!n.IsDefined() || n.IsNull()) fail(where, std::string("missing field '") + key + "'");
    return n;
  }

  double toDouble(const YAML::Node& n, const std::string& where) {
    spend(1, where);
    return number(n, where);
  }

  std::uint64_t toUnsigned(const YAML::Node& n, const std::string& where, std::uint64_t max) {
    spend(1, where);
    if (!n.IsScalar()) fail(where, "expected a non-negative integer");
    const std::string& s = n.Scalar();
    if (s.empty() || s.find_first_not_of("0123456789") != std::string::npos)
      fail(where, "'" + s + "' is not a non-negative integer");
    errno = 0;
    const unsigned long long v = std::strtoull(s.c_str(), nullptr, 10);
    if (errno == ERANGE || v > max) fail(where, "'" + s + "' is out of range");
    return v;
  }

  bool toBool(const YAML::Node& n, const std::string& where) {
    spend(1, where);
    bool v = false;
    if (!n.IsScalar() || !YAML::convert<bool>::decode(n, v)) fail(where, "expected true or false");
    return v;
  }

  std::string toString(const YAML::Node& n, const std::string& where) {
    spend(1, where);
    if (!n.IsScalar()) fail(where, "expected a string");
    if (!isUtf8(n.Scalar())) fail(where, "is not valid UTF-8");
    return n.Scalar();
  }

  std::vector<std::string> toStrings(const YAML::Node& n, const std::string& where) {
    if (!n.IsSequence()) fail(where, "expected a list of strings");
    std::vector<std::string> out;
    for (std::size_t k = 0; k < n.size(); ++k) out.push_back(toString(n[k], where + "[" + std::to_string(k) + "]"));
    return out;
  }

  Eigen::VectorXd toVector(const YAML::Node& n, const std::string& where, Eigen::Index expected) {
    if (!n.IsSequence()) fail(where, "expected a list of numbers");
    if (static_cast<Eigen::Index>(n.size()) != expected)
      fail(where, "has " + std::to_string(n.size()) + " values, expected " + std::to_string(expected));
    spend(static_cast<std::size_t>(expected), where);
    Eigen::VectorXd v(expected);
    for (Eigen::Index k = 0; k < expected; ++k)
      v[k] = number(n[static_cast<std::size_t>(k)], where + "[" + std::to_string(k) + "]");
    return v;
  }

  Eigen::MatrixXd toMatrix(const YAML::Node& n, const std::string& where, Eigen::Index size) {
    if (!n.IsSequence()) fail(where, "expected a list of rows");
    if (static_cast<Eigen::Index>(n.size()) != size)
      fail(where, "has " + std::to_string(n.size()) + " rows, expected " + std::to_string(size));
    const std::size_t s = static_cast<std::size_t>(size);
    if (s != 0 && s > budget_ / s) fail(where, "is larger than the file can hold (aliases?)");
    Eigen::MatrixXd m(size, size);
    for (Eigen::Index r = 0; r < size; ++r)
      m.row(r) = toVector(n[static_cast<std::size_t>(r)], where + "[" + std::to_string(r) + "]", size).transpose();
    return m;
  }

 private:
  static double number(const YAML::Node& n, const std::string& where) {
    if (!n.IsScalar()) fail(where, "expected a number");
    const std::string& s = n.Scalar();
    char* end = nullptr;
    const double v = std::strtod(s.c_str(), &end);
    if (s.empty() || end != s.c_str() + s.size()) {
      // YAML's own spellings of NaN and infinity, which strtod does not know
      std::string lower;
      for (char c : s) lower += static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
      if (lower == ".nan" || lower == ".inf" || lower == "+.inf" || lower == "-.inf")
        fail(where, "value '" + s + "' is not finite");
      fail(where, "'" + s + "' is not a number");
    }
    if (!std::isfinite(v)) fail(where, "value '" + s + "' is not finite");
    return v;
  }

  void spend(std::size_t units, const std::string& where) {
    if (units > budget_) fail(where, "the document expands to far more values than its text holds (aliases?)");
    budget_ -= units;
  }

  std::size_t budget_;
};

void emitVector(YAML::Emitter* out, const Eigen::Ref<const Eigen::RowVectorXd>& v) {
  *out << YAML::Flow << YAML::BeginSeq;
  for (Eigen::Index k = 0; k < v.size(); ++k) *out << formatDouble(v[k]);
  *out << YAML::EndSeq;
}

void emitMatrix(YAML::Emitter* out, const Eigen::MatrixXd& m) {
  *out << YAML::Flow << YAML::BeginSeq;
  for (Eigen::Index r = 0; r < m.rows(); ++r) emitVector(out, m.row(r));
  *out << YAML::EndSeq;
}

core::TopoMap parseMap(const YAML::Node& root, std::size_t text_size) {
  Parser p(text_size);
  const std::string top = "map";
  if (!root.IsMap()) fail(top, "not a topo_em map file (the document is not a YAML mapping)");
  const std::string format = p.toString(p.field(root, "format", top), "format");
  if (format != kFormatName) fail("format", "is '" + format + "', expected '" + kFormatName + "'");
  const std::uint64_t version = p.toUnsigned(p.field(root, "version", top), "version", 1u << 30);
  if (version < static_cast<std::uint64_t>(kOldestMapFormatVersion) ||
      version > static_cast<std::uint64_t>(kMapFormatVersion))
    fail("version", "file has format version " + std::to_string(version) + ", this build reads versions " +
                        std::to_string(kOldestMapFormatVersion) + " to " + std::to_string(kMapFormatVersion));

  core::TopoMap map;
  map.feature_names = p.toStrings(p.field(root, "feature_names", top), "feature_names");
  map.feature_units = p.toStrings(p.field(root, "feature_units", top), "feature_units");
  const Eigen::Index m = static_cast<Eigen::Index>(map.feature_names.size());
  if (!map.feature_units.empty() && static_cast<Eigen::Index>(map.feature_units.size()) != m)
    fail("feature_units", "has " + std::to_string(map.feature_units.size()) + " entries, feature_names " +
                              std::to_string(m));
  map.entropy_mode = p.toString(p.field(root, "entropy_mode", top), "entropy_mode");
  // Optional: a file written before covariance types existed holds full covariances.
  if (root["covariance_type"].IsDefined() && !root["covariance_type"].IsNull())
    map.covariance_type = p.toString(root["covariance_type"], "covariance_type");
  map.stamp = p.toDouble(p.field(root, "stamp", top), "stamp");

  const YAML::Node report = p.field(root, "report", top);
  map.report.observations_used = static_cast<std::size_t>(p.toUnsigned(
      p.field(report, "observations_used", "report"), "report.observations_used", std::numeric_limits<std::size_t>::max()));
  map.report.em_iterations = static_cast<int>(p.toUnsigned(p.field(report, "em_iterations", "report"),
                                                         "report.em_iterations",
                                                         static_cast<std::uint64_t>(std::numeric_limits<int>::max())));
  map.report.log_likelihood = p.toDouble(p.field(report, "log_likelihood", "report"), "report.log_likelihood");
  map.report.delta = p.toDouble(p.field(report, "delta", "report"), "report.delta");
  map.report.converged = p.toBool(p.field(report, "converged", "report"), "report.converged");
  // Written since the state-count rule of issue 15; a file without them (older) loads with the
  // defaults (tau 1: observations counted independent, effective observations unknown = 0).
  if (report.IsMap() && report["autocorrelation_time"].IsDefined())
    map.report.autocorrelation_time =
        p.toDouble(p.field(report, "autocorrelation_time", "report"), "report.autocorrelation_time");
  if (report.IsMap() && report["effective_observations"].IsDefined())
    map.report.effective_observations =
        p.toDouble(p.field(report, "effective_observations", "report"), "report.effective_observations");

  const YAML::Node states = p.field(root, "states", top);
  if (!states.IsSequence()) fail("states", "expected a list of states");
  for (std::size_t j = 0; j < states.size(); ++j) {
    const std::string where = "states[" + std::to_string(j) + "]";
    const YAML::Node s = states[j];
    core::MapState st;
    st.id = static_cast<std::uint32_t>(
        p.toUnsigned(p.field(s, "id", where), joinPath(where, "id"), std::numeric_limits<std::uint32_t>::max()));
    st.weight = p.toDouble(p.field(s, "weight", where), joinPath(where, "weight"));
    st.observation_count = p.toDouble(p.field(s, "observation_count", where), joinPath(where, "observation_count"));
    st.entropy = p.toDouble(p.field(s, "entropy", where), joinPath(where, "entropy"));
    st.mean = p.toVector(p.field(s, "mean", where), joinPath(where, "mean"), m);
    st.covariance = p.toMatrix(p.field(s, "covariance", where), joinPath(where, "covariance"), m);
    // (m = 0: a 0 x 0 covariance is symmetric, and maxCoeff() of an empty matrix is undefined)
    if (m > 0) {
      const double scale = std::max(1e-300, st.covariance.cwiseAbs().maxCoeff());
      if ((st.covariance - st.covariance.transpose()).cwiseAbs().maxCoeff() > kSymmetryTolerance * scale)
        fail(joinPath(where, "covariance"), "is not symmetric");
    }
    map.states.push_back(std::move(st));
  }

  const YAML::Node transitions = p.field(root, "transitions", top);
  if (!transitions.IsSequence()) fail("transitions", "expected a list of rows (or [] when not estimated)");
  if (transitions.size() > 0) map.transitions = p.toMatrix(transitions, "transitions", map.numStates());
  if (version >= 2) {
    const YAML::Node counts = p.field(root, "transition_counts", top);
    if (!counts.IsSequence()) fail("transition_counts", "expected a list of rows (or [] when unknown)");
    if (counts.size() > 0) map.transition_counts = p.toMatrix(counts, "transition_counts", map.numStates());
  }

  const std::string invalid = map.validate();
  if (!invalid.empty()) fail(top, invalid);
  return map;
}

}  // namespace

std::string mapToYaml(const core::TopoMap& map) {
  YAML::Emitter out;
  out << YAML::BeginMap;
  out << YAML::Key << "format" << YAML::Value << kFormatName;
  out << YAML::Key << "version" << YAML::Value << kMapFormatVersion;
  out << YAML::Key << "feature_names" << YAML::Value << YAML::Flow << YAML::DoubleQuoted << map.feature_names;
  out << YAML::Key << "feature_units" << YAML::Value << YAML::Flow << YAML::DoubleQuoted << map.feature_units;
  out << YAML::Key << "entropy_mode" << YAML::Value << YAML::DoubleQuoted << map.entropy_mode;
  out << YAML::Key << "covariance_type" << YAML::Value << YAML::DoubleQuoted << map.covariance_type;
  out << YAML::Key << "stamp" << YAML::Value << formatDouble(map.stamp);
  out << YAML::Key << "report" << YAML::Value << YAML::BeginMap;
  out << YAML::Key << "observations_used" << YAML::Value << static_cast<unsigned long long>(map.report.observations_used);
  out << YAML::Key << "em_iterations" << YAML::Value << map.report.em_iterations;
  out << YAML::Key << "log_likelihood" << YAML::Value << formatDouble(map.report.log_likelihood);
  out << YAML::Key << "delta" << YAML::Value << formatDouble(map.report.delta);
  out << YAML::Key << "converged" << YAML::Value << map.report.converged;
  out << YAML::Key << "autocorrelation_time" << YAML::Value << formatDouble(map.report.autocorrelation_time);
  out << YAML::Key << "effective_observations" << YAML::Value << formatDouble(map.report.effective_observations);
  out << YAML::EndMap;
  out << YAML::Key << "states" << YAML::Value << YAML::BeginSeq;
  for (const core::MapState& s : map.states) {
    out << YAML::BeginMap;
    out << YAML::Key << "id" << YAML::Value << s.id;
    out << YAML::Key << "weight" << YAML::Value << formatDouble(s.weight);
    out << YAML::Key << "observation_count" << YAML::Value << formatDouble(s.observation_count);
    out << YAML::Key << "entropy" << YAML::Value << formatDouble(s.entropy);
    out << YAML::Key << "mean" << YAML::Value;
    emitVector(&out, s.mean.transpose());
    out << YAML::Key << "covariance" << YAML::Value;
    emitMatrix(&out, s.covariance);
    out << YAML::EndMap;
  }
  out << YAML::EndSeq;
  out << YAML::Key << "graph_edges" << YAML::Value << YAML::BeginSeq;
  const std::vector<core::GraphEdge> edges = map.transition_counts.rows() == map.numStates()
                                                ? core::graphEdges(map.transition_counts)
                                                : std::vector<core::GraphEdge>();
  for (const core::GraphEdge& e : edges) {
    out << YAML::Flow << YAML::BeginMap;
    out << YAML::Key << "from" << YAML::Value << map.states[static_cast<std::size_t>(e.from)].id;
    out << YAML::Key << "to" << YAML::Value << map.states[static_cast<std::size_t>(e.to)].id;
    out << YAML::Key << "count" << YAML::Value << formatDouble(e.count);
    out << YAML::Key << "share" << YAML::Value << formatDouble(e.share);
    out << YAML::EndMap;
  }
  out << YAML::EndSeq;
  out << YAML::Key << "transitions" << YAML::Value;
  emitMatrix(&out, map.transitions);
  out << YAML::Key << "transition_counts" << YAML::Value;
  emitMatrix(&out, map.transition_counts);
  out << YAML::EndMap;
  return std::string(out.c_str()) + "\n";
}

bool mapFromYaml(const std::string& text, core::TopoMap* map, std::string* error) {
  if (!map) {
    setError(error, "no target map given");
    return false;
  }
  try {
    const YAML::Node root = YAML::Load(text);
    core::TopoMap parsed = parseMap(root, text.size());
    *map = std::move(parsed);
    return true;
  } catch (const FormatError& e) {
    setError(error, e.what());
  } catch (const YAML::ParserException& e) {
    setError(error, "not valid YAML (line " + std::to_string(e.mark.line + 1) + ", column " +
                        std::to_string(e.mark.column + 1) + "): " + e.msg);
  } catch (const std::exception& e) {
    setError(error, std::string("cannot read map: ") + e.what());
  }
  return false;
}

bool saveMap(const core::TopoMap& map, const std::string& path, std::string* error) {
  const std::string invalid = map.validate();
  if (!invalid.empty()) {
    setError(error, "refusing to save an invalid map: " + invalid);
    return false;
  }
  if (path.empty()) {
    setError(error, "empty map file path");
    return false;
  }
  for (const std::vector<std::string>* names : {&map.feature_names, &map.feature_units}) {
    for (const std::string& name : *names) {
      if (!isUtf8(name)) {
        setError(error, "refusing to save feature name or unit '" + name + "': not valid UTF-8 (it would not read back)");
        return false;
      }
    }
  }
  if (!isUtf8(map.entropy_mode)) {
    setError(error, "refusing to save entropy_mode '" + map.entropy_mode + "': not valid UTF-8 (it would not read back)");
    return false;
  }
  const std::string text = mapToYaml(map);
  // Same directory as the target so rename() stays on one file system (and is atomic).
  std::string tmpl = path + ".tmp.XXXXXX";
  const int fd = ::mkstemp(&tmpl[0]);
  if (fd < 0) {
    setError(error, "cannot create a temporary file next to '" + path + "': " + std::strerror(errno));
    return false;
  }
  auto abandon = [&](const std::string& what) {
    const int saved = errno;
    ::close(fd);
    ::unlink(tmpl.c_str());
    setError(error, what + " '" + tmpl + "': " + std::strerror(saved));
    return false;
  };
  std::size_t written = 0;
  while (written < text.size()) {
    const ssize_t w = ::write(fd, text.data() + written, text.size() - written);
    if (w < 0) {
      if (errno == EINTR) continue;
      return abandon("cannot write");
    }
    written += static_cast<std::size_t>(w);
  }
  // mkstemp creates 0600; a map is meant to be shared like any config file.
  if (::fchmod(fd, 0644) != 0) return abandon("cannot set permissions of");
  if (::fsync(fd) != 0) return abandon("cannot flush");
  if (::close(fd) != 0) {
    const int saved = errno;
    ::unlink(tmpl.c_str());
    setError(error, "cannot close '" + tmpl + "': " + std::strerror(saved));
    return false;
  }
  if (::rename(tmpl.c_str(), path.c_str()) != 0) {
    const int saved = errno;
    ::unlink(tmpl.c_str());
    setError(error, "cannot rename '" + tmpl + "' to '" + path + "': " + std::strerror(saved));
    return false;
  }
  // Persist the rename itself; failing here leaves a complete file, so it is not an error.
  const std::size_t slash = path.find_last_of('/');
  const std::string dir = slash == std::string::npos ? "." : (slash == 0 ? "/" : path.substr(0, slash));
  const int dfd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY);
  if (dfd >= 0) {
    ::fsync(dfd);
    ::close(dfd);
  }
  return true;
}

bool loadMap(const std::string& path, core::TopoMap* map, std::string* error) {
  std::FILE* f = std::fopen(path.c_str(), "rb");
  if (!f) {
    setError(error, "cannot open map file '" + path + "': " + std::strerror(errno));
    return false;
  }
  std::string text;
  char buf[65536];
  std::size_t got = 0;
  while ((got = std::fread(buf, 1, sizeof(buf), f)) > 0) {
    text.append(buf, got);
    if (text.size() > kMaxFileBytes) {
      std::fclose(f);
      setError(error, "map file '" + path + "' is larger than " + std::to_string(kMaxFileBytes >> 20) + " MiB");
      return false;
    }
  }
  const bool read_error = std::ferror(f) != 0;
  std::fclose(f);
  if (read_error) {
    setError(error, "cannot read map file '" + path + "'");
    return false;
  }
  std::string why;
  if (!mapFromYaml(text, map, &why)) {
    setError(error, "map file '" + path + "': " + why);
    return false;
  }
  return true;
}

bool checkCompatible(const core::TopoMap& map, const std::vector<std::string>& expected_feature_names,
                     std::string* error) {
  if (map.feature_names == expected_feature_names) return true;
  auto list = [](const std::vector<std::string>& v) {
    std::string s = "[";
    for (std::size_t k = 0; k < v.size(); ++k) s += (k ? ", " : "") + v[k];
    return s + "]";
  };
  std::ostringstream err;
  err << "map is of another feature set: it has " << map.feature_names.size() << " features "
      << list(map.feature_names) << ", expected " << expected_feature_names.size() << " "
      << list(expected_feature_names);
  const std::size_t common = std::min(map.feature_names.size(), expected_feature_names.size());
  for (std::size_t k = 0; k < common; ++k) {
    if (map.feature_names[k] != expected_feature_names[k]) {
      err << " (first difference at index " << k << ": '" << map.feature_names[k] << "' vs '"
          << expected_feature_names[k] << "')";
      break;
    }
  }
  setError(error, err.str());
  return false;
}

}  // namespace io
}  // namespace topo_em
