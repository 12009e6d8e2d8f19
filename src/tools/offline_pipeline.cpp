#include "topo_em/tools/offline_pipeline.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <limits>
#include <memory>
#include <regex>
#include <set>
#include <sstream>
#include <utility>

#include <yaml-cpp/yaml.h>

namespace topo_em {
namespace tools {

namespace {

// ---------------------------------------------------------------------------------------------
// YAML scalars typed the way rosparam types them. rosparam loads files with PyYAML, which
// resolves plain scalars by the YAML 1.1 rules below (resolver.py); the nodelets then see
// XmlRpc ints, doubles, bools and strings. Quoted scalars are strings.

enum class Kind { kNull, kBool, kInt, kDouble, kString, kList, kMap, kUnsupported };

const char* kindName(Kind k) {
  switch (k) {
    case Kind::kNull: return "null";
    case Kind::kBool: return "bool";
    case Kind::kInt: return "int";
    case Kind::kDouble: return "double";
    case Kind::kString: return "string";
    case Kind::kList: return "list";
    case Kind::kMap: return "dictionary";
    case Kind::kUnsupported: return "rosparam deg()/rad() expression (not supported offline: write radians)";
  }
  return "unknown";
}

struct Scalar {
  Kind kind = Kind::kNull;
  bool b = false;
  long long i = 0;
  double d = 0.0;
  std::string s;
};

std::string withoutUnderscores(const std::string& s) {
  std::string out;
  for (char c : s)
    if (c != '_') out.push_back(c);
  return out;
}

// "1:20:30" -> 1*3600 + 20*60 + 30 (YAML 1.1 sexagesimal); the last part may carry a fraction.
double sexagesimal(const std::string& text) {
  double value = 0.0;
  std::stringstream ss(text);
  std::string part;
  while (std::getline(ss, part, ':')) value = value * 60.0 + std::strtod(part.c_str(), nullptr);
  return value;
}

bool parseInt(std::string text, long long* out) {
  text = withoutUnderscores(text);
  bool negative = false;
  if (!text.empty() && (text[0] == '-' || text[0] == '+')) {
    negative = text[0] == '-';
    text.erase(0, 1);
  }
  long double v = 0;
  if (text.find(':') != std::string::npos) {
    v = sexagesimal(text);
  } else {
    int base = 10;
    std::size_t skip = 0;
    if (text.size() > 1 && text[0] == '0' && (text[1] == 'b' || text[1] == 'x')) {
      base = text[1] == 'b' ? 2 : 16;
      skip = 2;
    } else if (text.size() > 1 && text[0] == '0') {
      base = 8;
      skip = 1;
    }
    for (std::size_t k = skip; k < text.size(); ++k) {
      const char c = text[k];
      const int digit = c >= '0' && c <= '9' ? c - '0' : c >= 'a' && c <= 'f' ? c - 'a' + 10 : c - 'A' + 10;
      v = v * base + digit;
      if (v > 1e19L) return false;
    }
  }
  if (negative) v = -v;
  // XmlRpc ints are 32 bits: rosparam cannot store a larger int.
  if (v > std::numeric_limits<int>::max() || v < std::numeric_limits<int>::min()) return false;
  *out = static_cast<long long>(v);
  return true;
}

double parseFloat(std::string text) {
  text = withoutUnderscores(text);
  const std::string lower = [&] {
    std::string l = text;
    std::transform(l.begin(), l.end(), l.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
    return l;
  }();
  if (lower == ".nan") return std::numeric_limits<double>::quiet_NaN();
  if (lower == ".inf" || lower == "+.inf") return std::numeric_limits<double>::infinity();
  if (lower == "-.inf") return -std::numeric_limits<double>::infinity();
  if (text.find(':') != std::string::npos) {
    const bool negative = text[0] == '-';
    const double v = sexagesimal(text[0] == '-' || text[0] == '+' ? text.substr(1) : text);
    return negative ? -v : v;
  }
  return std::strtod(text.c_str(), nullptr);
}

Scalar resolve(const YAML::Node& node) {
  Scalar out;
  if (!node.IsDefined() || node.IsNull()) return out;
  if (node.IsSequence()) {
    out.kind = Kind::kList;
    return out;
  }
  if (node.IsMap()) {
    out.kind = Kind::kMap;
    return out;
  }
  const std::string& text = node.Scalar();
  const std::string& tag = node.Tag();
  static const std::regex bool_re("^(?:yes|Yes|YES|no|No|NO|true|True|TRUE|false|False|FALSE|on|On|ON|off|Off|OFF)$");
  static const std::regex int_re(
      "^(?:[-+]?0b[0-1_]+|[-+]?0[0-7_]+|[-+]?(?:0|[1-9][0-9_]*)|[-+]?0x[0-9a-fA-F_]+|[-+]?[1-9][0-9_]*(?::[0-5]?[0-9])+)$");
  static const std::regex float_re(
      "^(?:[-+]?(?:[0-9][0-9_]*)\\.[0-9_]*(?:[eE][-+][0-9]+)?|\\.[0-9_]+(?:[eE][-+][0-9]+)?"
      "|[-+]?[0-9][0-9_]*(?::[0-5]?[0-9])+\\.[0-9_]*|[-+]?\\.(?:inf|Inf|INF)|\\.(?:nan|NaN|NAN))$");
  static const std::regex angle_re("^(?:deg|rad)\\([^\\)]*\\)$");  // rosparam's own implicit resolvers
  const std::string std_tag = "tag:yaml.org,2002:";
  auto asBool = [&] {
    out.kind = Kind::kBool;
    out.b = text == "yes" || text == "Yes" || text == "YES" || text == "true" || text == "True" || text == "TRUE" ||
            text == "on" || text == "On" || text == "ON";
  };
  auto asString = [&] {
    out.kind = Kind::kString;
    out.s = text;
  };
  if (tag == "!" || tag == std_tag + "str") {
    asString();
  } else if (tag == std_tag + "bool") {
    if (std::regex_match(text, bool_re)) asBool();
    else asString();
  } else if (tag == std_tag + "int") {
    if (parseInt(text, &out.i)) out.kind = Kind::kInt;
    else asString();
  } else if (tag == std_tag + "float") {
    out.kind = Kind::kDouble;
    out.d = parseFloat(text);
  } else if (std::regex_match(text, bool_re)) {
    asBool();
  } else if (std::regex_match(text, int_re)) {
    if (parseInt(text, &out.i)) out.kind = Kind::kInt;
    else asString();
  } else if (std::regex_match(text, float_re)) {
    out.kind = Kind::kDouble;
    out.d = parseFloat(text);
  } else if (std::regex_match(text, angle_re)) {
    out.kind = Kind::kUnsupported;
  } else {
    asString();
  }
  return out;
}

// ---------------------------------------------------------------------------------------------
// Converters of one YAML value to a parameter's type: false when it has another type.
bool number(const YAML::Node& n, double* out) {
  const Scalar s = resolve(n);
  if (s.kind == Kind::kDouble) *out = s.d;
  else if (s.kind == Kind::kInt) *out = static_cast<double>(s.i);
  else return false;
  return true;
}

template <class T, class M>
bool as(const YAML::Node& n, Kind kind, M Scalar::*member, T* out) {
  const Scalar s = resolve(n);
  if (s.kind != kind) return false;
  *out = static_cast<T>(s.*member);
  return true;
}

bool text(const YAML::Node& n, std::string* out) { return as(n, Kind::kString, &Scalar::s, out); }

template <class T, class As>
auto list(As element) {
  return [element](const YAML::Node& n, std::vector<T>* out) {
    if (!n.IsSequence()) return false;
    for (const YAML::Node& e : n) {
      out->emplace_back();
      if (!element(e, &out->back())) return false;
    }
    return true;
  };
}

// One section (a YAML map) as a param_tables.h source, with the semantics of ros/params.h's
// RosParamSource: an absent key keeps the value, a key of an incompatible type is an error
// naming it, an int is accepted for a double. Every key a reader asks for is remembered, so
// that unused() can list the keys no reader knows (most likely misspelt).
class YamlSource {
 public:
  YamlSource() = default;
  /// The section `name` ("mapper"): its keys are named "mapper/<key>", nested ones "<where>.<key>".
  YamlSource(const YAML::Node& section, const std::string& name)
      : YamlSource(section, section, name, true, std::make_shared<std::set<std::string>>()) {}

  bool get(const std::string& key, double* v, std::string* error) const {
    return read(key, "number", number, v, error);
  }
  bool get(const std::string& key, int* v, std::string* error) const {
    return read(key, "int", [](const YAML::Node& n, int* out) { return as(n, Kind::kInt, &Scalar::i, out); }, v, error);
  }
  bool get(const std::string& key, bool* v, std::string* error) const {
    return read(key, "bool", [](const YAML::Node& n, bool* out) { return as(n, Kind::kBool, &Scalar::b, out); }, v,
                error);
  }
  bool get(const std::string& key, std::string* v, std::string* error) const {
    return read(key, "string", text, v, error);
  }
  bool get(const std::string& key, std::vector<double>* v, std::string* error) const {
    return read(key, "list of numbers", list<double>(number), v, error);
  }
  bool get(const std::string& key, std::vector<std::string>* v, std::string* error) const {
    return read(key, "list of strings", list<std::string>(text), v, error);
  }

  bool has(const std::string& key) const {
    used_->insert(name(key));
    return node_.IsMap() && node_[key].IsDefined();
  }
  YamlSource member(const std::string& key) const {
    return child(has(key) ? node_[key] : YAML::Node(), name(key));
  }
  std::size_t size() const { return node_.IsSequence() ? node_.size() : 0; }
  YamlSource element(std::size_t k) const { return child(node_[k], where_ + "[" + std::to_string(k) + "]"); }
  bool isDict() const { return node_.IsMap(); }
  const std::string& where() const { return where_; }
  /// Without a parameter server, only a parameter of the same nodelet can be named: `name` or
  /// `~name`, a key of the section.
  bool lookup(const std::string& key, const std::string& param, YamlSource* out, std::string* error) const {
    const std::string local = param.substr(param.rfind('~', 0) == 0 ? 1 : 0);
    const YamlSource root(root_, root_, top_name_, true, used_);
    if (local.empty() || local.find('/') != std::string::npos || !root.has(local)) {
      if (error)
        *error = name(key) + " names " + param + ", which is not a key of " + top_name_ +
                 " (offline, only the same nodelet's parameters can be named)";
      return false;
    }
    *out = root.member(local);
    return true;
  }

  /// Keys no reader asked for, as warnings.
  void unused(std::vector<std::string>* warnings) const {
    if (warnings) unusedIn(root_, top_name_, true, warnings);
  }

 private:
  YamlSource(const YAML::Node& node, const YAML::Node& root, std::string where, bool top,
             std::shared_ptr<std::set<std::string>> used)
      : node_(node), root_(root), where_(std::move(where)), top_name_(top ? where_ : std::string()), top_(top),
        used_(std::move(used)) {}

  YamlSource child(const YAML::Node& node, const std::string& where) const {
    YamlSource c(node, root_, where, false, used_);
    c.top_name_ = top_name_;
    return c;
  }
  std::string name(const std::string& key) const { return where_ + (top_ ? "/" : ".") + key; }

  template <class T, class As>
  bool read(const std::string& key, const char* expected, As as, T* value, std::string* error) const {
    if (!has(key)) return true;
    const YAML::Node n = node_[key];
    T out{};
    if (as(n, &out)) {
      *value = std::move(out);
      return true;
    }
    if (error) *error = "parameter " + name(key) + " must be a " + expected + ", got a " + kindName(resolve(n).kind);
    return false;
  }
  void unusedIn(const YAML::Node& node, const std::string& where, bool top, std::vector<std::string>* warnings) const {
    if (node.IsSequence()) {
      for (std::size_t k = 0; k < node.size(); ++k)
        unusedIn(node[k], where + "[" + std::to_string(k) + "]", false, warnings);
      return;
    }
    if (!node.IsMap()) return;
    for (const auto& kv : node) {
      const std::string n = where + (top ? "/" : ".") + kv.first.Scalar();
      if (used_->count(n)) unusedIn(kv.second, n, false, warnings);
      else warnings->push_back("parameter " + n + " is not a parameter of this nodelet: ignored");
    }
  }

  YAML::Node node_, root_;
  std::string where_;
  std::string top_name_;  ///< the section's name
  bool top_ = false;
  std::shared_ptr<std::set<std::string>> used_;  ///< names of the keys read, shared by the section's sources
};

bool parseSectionNode(ConfigSection section, const YAML::Node& node, PipelineConfig* out, std::string* error,
                      std::vector<std::string>* warnings) {
  const std::string name = toString(section);
  if (node.IsDefined() && !node.IsNull() && !node.IsMap()) {
    if (error) *error = "parameters " + name + "/ must be a dictionary of parameters";
    return false;
  }
  // Null (an empty file or an empty section) reads as "nothing set".
  const YamlSource p(node.IsMap() ? node : YAML::Node(YAML::NodeType::Map), name);
  switch (section) {
    case ConfigSection::kFeatures: {
      FeaturesSection f;
      if (!readParams(p, &f, error)) return false;
      out->features = std::move(f);
      out->has_features_section = true;
      break;
    }
    case ConfigSection::kMapper: {
      MapperSection m;
      if (!readParams(p, &m, error)) return false;
      out->mapper = std::move(m);
      break;
    }
    case ConfigSection::kLocalizer: {
      LocalizerNodeParams l;
      if (!readParams(p, &l, error)) return false;
      out->localizer = l.hmm;
      break;
    }
  }
  p.unused(warnings);
  return true;
}

bool loadYaml(const std::string& text, YAML::Node* node, std::string* error) {
  try {
    *node = YAML::Load(text);
    return true;
  } catch (const YAML::Exception& e) {
    if (error) *error = std::string("not valid YAML: ") + e.what();
    return false;
  }
}

}  // namespace

const char* toString(ConfigSection section) {
  switch (section) {
    case ConfigSection::kFeatures: return "features";
    case ConfigSection::kMapper: return "mapper";
    case ConfigSection::kLocalizer: return "localizer";
  }
  return "?";
}

bool parsePipelineConfig(const std::string& yaml_text, PipelineConfig* config, std::string* error,
                         std::vector<std::string>* warnings) {
  YAML::Node root;
  if (!loadYaml(yaml_text, &root, error)) return false;
  if (root.IsDefined() && !root.IsNull() && !root.IsMap()) {
    if (error) *error = "the parameter file must be a dictionary with the sections features, mapper, localizer";
    return false;
  }
  PipelineConfig out;
  if (root.IsMap()) {
    for (const auto& kv : root) {
      const std::string key = kv.first.Scalar();
      if (key != "features" && key != "mapper" && key != "localizer") {
        if (error)
          *error = "unknown top-level key '" + key +
                   "': the parameter file has the sections features, mapper and localizer (pass a single nodelet's "
                   "file with --features-params, --mapper-params or --localizer-params)";
        return false;
      }
    }
    for (ConfigSection s : {ConfigSection::kFeatures, ConfigSection::kMapper, ConfigSection::kLocalizer}) {
      const YAML::Node node = root[toString(s)];
      if (!node.IsDefined()) continue;
      if (!parseSectionNode(s, node, &out, error, warnings)) return false;
    }
  }
  *config = std::move(out);
  return true;
}

bool parseConfigSection(ConfigSection section, const std::string& yaml_text, PipelineConfig* config,
                        std::string* error, std::vector<std::string>* warnings) {
  YAML::Node root;
  if (!loadYaml(yaml_text, &root, error)) return false;
  PipelineConfig out = *config;
  if (!parseSectionNode(section, root, &out, error, warnings)) return false;
  *config = std::move(out);
  return true;
}

bool readTextFile(const std::string& path, std::string* text, std::string* error) {
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    if (error) *error = "cannot open " + path;
    return false;
  }
  std::ostringstream ss;
  ss << in.rdbuf();
  if (in.bad()) {
    if (error) *error = "cannot read " + path;
    return false;
  }
  *text = ss.str();
  return true;
}

// ---------------------------------------------------------------------------------------------

OfflinePipeline::OfflinePipeline(PipelineConfig config) : config_(std::move(config)) {
  extractor_ = std::make_unique<core::FeatureExtractor>(config_.features.extractor);
  error_ = setUp();
  // An invalid pipeline still has a mapper (it ignores readings), so the accessors stay valid.
  if (!mapper_) mapper_ = std::make_unique<core::OnlineMapper>(config_.mapper.online, mapped_.names, mapped_.units);
}

std::string OfflinePipeline::setUp() {
  if (!extractor_->ok()) return ("bad feature configuration: " + extractor_->error());
  const auto& sensors = extractor_->params().sensors;
  if (config_.has_features_section && config_.features.sources.size() != sensors.size())
    return ("features: sensors and sources disagree");
  const std::string publish_on = config_.features.publish_on.empty() ? sensors.front().name : config_.features.publish_on;
  const int publish_index = extractor_->sensorIndex(publish_on);
  if (publish_index < 0) return ("features: publish_on names no configured sensor: " + publish_on);
  publish_on_ = static_cast<std::size_t>(publish_index);
  // The features nodelet's rule: the sensors no selected feature uses are not read; publish_on
  // is, for its stamps, unless a timer publishes (publish_rate > 0).
  needed_ = core::neededSensors(extractor_->params(), config_.features.publish_rate > 0.0 ? "" : publish_on);
  decimator_ = core::StampDecimator(config_.features.min_publish_interval);
  if (!(config_.features.publish_rate >= 0.0) || !std::isfinite(config_.features.publish_rate))
    return ("features: publish_rate must be finite and >= 0");
  if (!(config_.features.min_publish_interval >= 0.0) || !std::isfinite(config_.features.min_publish_interval))
    return ("features: min_publish_interval must be finite and >= 0");

  // The mapper nodelet's initialiseFeatures(): its ~features (or all), bounds from the
  // observations unless overridden.
  const std::string selection_problem =
      core::selectFeatures(extractor_->featureSet(), config_.mapper.features, config_.mapper.feature_lower,
                           config_.mapper.feature_upper, &mapped_, &selection_);
  if (!selection_problem.empty()) return "mapper: " + selection_problem;
  config_.mapper.online.dynamic_em.feature_lower = mapped_.lower;
  config_.mapper.online.dynamic_em.feature_upper = mapped_.upper;
  std::string problem = config_.mapper.online.validate();
  if (problem.empty()) problem = config_.mapper.validate();
  if (!problem.empty()) return ("mapper: " + problem);
  problem = config_.localizer.validate();
  if (!problem.empty()) return ("localizer: " + problem);
  mapper_ = std::make_unique<core::OnlineMapper>(config_.mapper.online, mapped_.names, mapped_.units);
  return "";
}

int OfflinePipeline::sourceIndex(const std::string& name) const { return extractor_->sensorIndex(name); }

OfflinePipeline::ReadingResult OfflinePipeline::addReading(std::size_t source, double stamp,
                                                           const core::FreeAreaReading& reading, bool may_emit) {
  ++counters_.readings;
  ReadingResult result;
  const auto& sensors = extractor_->params().sensors;
  if (!ok() || source >= sensors.size()) {
    ++counters_.readings_ignored;
    return result;
  }
  if (!needed_.needed(source)) {
    ++counters_.readings_unused;
    result.status = core::AddStatus::kUnusedSensor;
    return result;
  }
  // As the features nodelet: a trigger's stamp only, otherwise the reading (addMessage).
  result.status = extractor_->addMessage(source, stamp, reading);
  switch (result.status) {
    case core::AddStatus::kAdded:
    case core::AddStatus::kUnusable:
      break;
    case core::AddStatus::kTimeReset:
      ++counters_.time_resets;
      break;
    default:
      ++counters_.readings_ignored;
      return result;
  }
  // The nodelet publishes on each publish_on message; with publish_rate > 0 its parameter file
  // documents the timer as the replacement ("... or, when > 0, at this rate"), which is what is
  // done here.
  if (may_emit && source == publish_on_ && config_.features.publish_rate <= 0.0 && decimator_.pass(stamp)) {
    emit(stamp);
    result.emitted = true;
  }
  // Time went back (a bag loop): the windows restarted at this stamp, and so does the clock.
  newest_ = have_newest_ && result.status != core::AddStatus::kTimeReset ? std::max(newest_, stamp) : stamp;
  have_newest_ = true;
  return result;
}

std::size_t OfflinePipeline::advanceClock(double now) {
  const double rate = config_.features.publish_rate;
  if (!ok() || rate <= 0.0 || !std::isfinite(now)) return 0;
  const double period = 1.0 / rate;
  if (!clock_started_) {
    clock_started_ = true;
    next_tick_ = now + period;
    return 0;
  }
  if (now < next_tick_ - 2.0 * period) next_tick_ = now + period;  // clock went back (bag loop): restart the timer
  std::size_t emitted = 0;
  while (next_tick_ <= now) {
    // At the tick, or at the newest reading if that is later (a sensor clock ahead of this
    // one): a sensor that fell silent times out rather than repeat its last values.
    if (have_newest_) {
      emit(std::max(next_tick_, newest_));
      ++emitted;
    }
    next_tick_ += period;
  }
  return emitted;
}

void OfflinePipeline::emit(double stamp) {
  const core::Observation o = extractor_->observe(stamp);
  ObservationRecord rec;
  rec.stamp = stamp;
  rec.values.resize(static_cast<Eigen::Index>(selection_.size()));
  int present = 0;
  for (std::size_t k = 0; k < selection_.size(); ++k) {
    const double v = o.values[selection_[k]];
    // The Observation message cannot carry a non-finite value: the nodelet marks it missing.
    rec.values[static_cast<Eigen::Index>(k)] = std::isfinite(v) ? v : std::numeric_limits<double>::quiet_NaN();
    present += std::isfinite(v) ? 1 : 0;
  }
  ++counters_.observations;
  if (present == static_cast<int>(selection_.size())) ++counters_.complete_observations;
  if (present == 0) ++counters_.empty_observations;
  observations_.push_back(std::move(rec));
  if (!mapping_) return;
  mapper_->addObservation(observations_.back().values, stamp);

  // The mapper nodelet's worker loop, one observation per batch: the same schedule.
  const core::RefitSchedule::Decision decision =
      schedule_.observe(stamp, mapper_->dynamicEm().storeSize(), config_.mapper.refitSchedule());
  counters_.refits_skipped = schedule_.skipped();
  if (decision == core::RefitSchedule::Decision::kRefit) refit();
}

void OfflinePipeline::refit() {
  const auto start = std::chrono::steady_clock::now();
  const core::FitResult r = mapper_->refit();
  counters_.refit_wall_ms +=
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  ++counters_.refits;
  if (!r.fitted) ++counters_.refits_not_fitted;
  else if (r.hit_outer_cap || !r.report.converged) ++counters_.refits_unconverged;
}

PipelineResult OfflinePipeline::finish(bool viterbi) {
  PipelineResult result;
  if (!ok()) {
    result.error = error_;
    return result;
  }
  if (config_.final_refit) {
    const auto start = std::chrono::steady_clock::now();
    // The map of the whole recording: searched, however recent the last scheduled search was.
    mapper_->requestSearch();
    result.final_fit = mapper_->refit();
    counters_.refit_wall_ms +=
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
    ++counters_.refits;
    if (!result.final_fit.fitted) ++counters_.refits_not_fitted;
    else if (result.final_fit.hit_outer_cap || !result.final_fit.report.converged) ++counters_.refits_unconverged;
  }
  if (!mapper_->hasMap()) {
    result.error = "no map could be fitted: " +
                   (result.final_fit.message.empty()
                        ? std::string(config_.final_refit ? "no observation" : "no scheduled re-fit gave a map")
                        : result.final_fit.message);
    return result;
  }
  result.map = mapper_->map();
  runLocalizer(viterbi, &result);
  return result;
}

PipelineResult OfflinePipeline::localize(const core::TopoMap& map, bool viterbi) {
  PipelineResult result;
  if (!ok()) {
    result.error = error_;
    return result;
  }
  if (map.numStates() == 0) {
    result.error = "the map has no state";
    return result;
  }
  if (static_cast<std::size_t>(map.numFeatures()) != mapped_.size()) {
    result.error = "the map has " + std::to_string(map.numFeatures()) + " features, the pipeline maps " +
                   std::to_string(mapped_.size());
    return result;
  }
  result.map = map;
  runLocalizer(viterbi, &result);
  return result;
}

void OfflinePipeline::runLocalizer(bool viterbi, PipelineResult* out) {
  PipelineResult& result = *out;
  const std::size_t t_count = observations_.size();
  result.states.resize(t_count);

  if (viterbi) {
    Eigen::MatrixXd o(static_cast<Eigen::Index>(t_count), static_cast<Eigen::Index>(mapped_.size()));
    for (std::size_t t = 0; t < t_count; ++t) o.row(static_cast<Eigen::Index>(t)) = observations_[t].values.transpose();
    const core::ViterbiResult path = core::viterbi(result.map, o, config_.localizer);
    if (!path.error.empty()) {
      result.error = "viterbi: " + path.error;
      return;
    }
    const core::SmootherResult smoothed = core::smooth(result.map, o, config_.localizer);
    if (!smoothed.error.empty()) {
      result.error = "forward-backward: " + smoothed.error;
      return;
    }
    counters_.unlikely_steps = path.unlikely_rows;
    for (std::size_t t = 0; t < t_count; ++t) {
      StateEstimate& s = result.states[t];
      s.state_index = path.path[t];
      s.state_id = result.map.states[static_cast<std::size_t>(s.state_index)].id;
      s.posterior = smoothed.posteriors(static_cast<Eigen::Index>(t), s.state_index);
    }
    result.log_likelihood = path.log_probability;
  } else {
    // The localizer nodelet: forward filter, reset when the stamp goes back (a bag loop).
    core::HmmFilter filter(config_.localizer);
    const std::string problem = filter.setMap(result.map);
    if (!problem.empty()) {
      result.error = "localizer: " + problem;
      return;
    }
    for (std::size_t t = 0; t < t_count; ++t) {
      if (t > 0 && observations_[t].stamp < observations_[t - 1].stamp) {
        filter.reset();
        ++counters_.localizer_resets;
      }
      const core::HmmUpdate u = filter.update(observations_[t].values);
      StateEstimate& s = result.states[t];
      s.state_index = u.best_index;
      s.state_id = u.best_id;
      s.posterior = u.best_probability;
      s.status = u.status;
      if (u.status == core::HmmUpdateStatus::kUpdated) result.log_likelihood += u.log_predictive;
      if (u.status == core::HmmUpdateStatus::kAllUnlikely) ++counters_.unlikely_steps;
    }
  }
  result.ok = true;
}

// ---------------------------------------------------------------------------------------------

std::string configureForCarmen(const CarmenOptions& options, PipelineConfig* config) {
  FeaturesSection& f = config->features;
  if (!config->has_features_section) {
    // No features section: one source per default sensor of the core extractor (a laser, a
    // sonar ring), with the nodelet's defaults (param_tables.h): the laser a SICK LMS 2xx
    // (80 m) over 180 degrees under the shipped 20 m place cap, with the bounds the features
    // nodelet gives that laser, so a bare --carmen run is the shipped configuration's.
    f.sources.clear();
    for (core::SensorConfig& sc : f.extractor.sensors) {
      SensorSource s;
      s.name = sc.name;
      s.topic = sc.name;
      s.kind = sc.kind;
      s.type = sc.kind == core::SensorKind::kLaser ? SensorInputType::kLaserScan : SensorInputType::kSonarPointCloud;
      if (sc.kind == core::SensorKind::kLaser) {
        s.laser.max_range = defaults::kLaserMaxRange;
        param_tables::laserBounds(s.laser, M_PI, &sc);
      }
      f.sources.push_back(s);
    }
  }
  const auto laser = std::find_if(f.sources.begin(), f.sources.end(),
                                  [](const SensorSource& s) { return s.kind == core::SensorKind::kLaser; });
  if (laser == f.sources.end()) return "no laser sensor is configured (features/sensors)";
  f.publish_on = laser->name;
  f.publish_rate = 0.0;
  f.extractor.window = options.window_scans;
  f.extractor.min_count = options.min_count;
  std::vector<std::string> features = options.features;
  if (features.empty()) {
    // The configured features of this laser (a CARMEN log has a front laser only; without a
    // features section, the shipped ones), so a robot's features file means the same on a
    // CARMEN log as on a bag.
    const std::string prefix = laser->name + "_";
    for (const std::string& name : f.extractor.features)
      if (name.compare(0, prefix.size(), prefix) == 0) features.push_back(name);
  }
  if (features.empty()) features = defaults::features(laser->name);
  f.extractor.features = features;
  const std::string problem = f.extractor.validate();
  return problem.empty() ? "" : "features for the CARMEN log: " + problem;
}

bool feedCarmenLog(const io::CarmenLog& raw_log, OfflinePipeline* pipeline, CarmenFeedReport* report, std::string* error,
                   const std::function<void(std::size_t, std::size_t)>& progress) {
  // The stamps carmen_to_bag writes: one clock, strictly increasing in file order.
  io::CarmenLog log = raw_log;
  CarmenFeedReport rep;
  rep.stamps = io::repairCarmenStamps(&log);
  const bool has_flaser = std::any_of(log.lasers.begin(), log.lasers.end(),
                                      [](const core::CarmenLaser& l) { return l.tag == "FLASER"; });
  rep.laser_tag = has_flaser ? "FLASER" : "ROBOTLASER1";
  std::vector<const core::CarmenLaser*> front;
  for (const core::CarmenLaser& l : log.lasers) {
    if (l.tag == rep.laser_tag) front.push_back(&l);
    else ++rep.other_lasers_ignored;
  }
  if (front.empty()) {
    if (error) *error = "the log has no FLASER or ROBOTLASER1 scan";
    return false;
  }
  const PipelineConfig& config = pipeline->config();
  const int laser_index = pipeline->sourceIndex(config.features.publish_on);
  if (!pipeline->ok() || laser_index < 0 || static_cast<std::size_t>(laser_index) >= config.features.sources.size()) {
    if (error) *error = pipeline->ok() ? "the pipeline was not configured with configureForCarmen()" : pipeline->error();
    return false;
  }
  const SensorSource& laser_source = config.features.sources[static_cast<std::size_t>(laser_index)];
  const core::LaserFreeAreaCalculator laser(laser_source.laser);
  constexpr double kFlaserDefaultRangeMax = 80.0;  // CARMEN's, when the log does not say [m]
  const double fallback_max = laser_source.laser.max_range > 0.0 ? laser_source.laser.max_range : kFlaserDefaultRangeMax;
  const double range_max = log.paramAsDouble("robot_front_laser_max", fallback_max);

  int sonar_index = -1;
  for (std::size_t k = 0; k < config.features.sources.size() && sonar_index < 0; ++k)
    if (config.features.sources[k].kind == core::SensorKind::kSonar) sonar_index = static_cast<int>(k);
  double sonar_min = 0.0, sonar_max = 5.0;
  if (sonar_index >= 0) {
    const SensorSource& s = config.features.sources[static_cast<std::size_t>(sonar_index)];
    if (!s.sonar.transducers.empty()) {
      sonar_min = s.sonar.transducers.front().min_range;
      sonar_max = s.sonar.transducers.front().max_range;
    } else {
      sonar_max = pipeline->extractor().params().sensors[static_cast<std::size_t>(sonar_index)].max_range;
    }
  }

  // Sonar records go in between the scans, at their timestamp mapped linearly onto the scan
  // clock, kept strictly inside (k, k + 1) so they precede scan k + 1's observation.
  std::size_t next_sonar = 0;
  auto feedSonarBefore = [&](std::size_t k) {
    while (next_sonar < log.sonars.size() && (k >= front.size() || log.sonars[next_sonar].timestamp < front[k]->timestamp)) {
      const core::CarmenSonar& rec = log.sonars[next_sonar++];
      if (sonar_index < 0) {
        ++rep.sonar_ignored;
        continue;
      }
      if (!pipeline->neededSensors().needed(static_cast<std::size_t>(sonar_index))) {
        ++rep.sonar_unused;  // no selected feature uses the sonar: the nodelet would not subscribe
        continue;
      }
      double clock;
      if (k == 0) {
        clock = -0.5;
      } else {
        const double t0 = front[k - 1]->timestamp;
        const double t1 = k < front.size() ? front[k]->timestamp : t0 + 1.0;
        const double frac = t1 > t0 ? (rec.timestamp - t0) / (t1 - t0) : 0.5;
        clock = static_cast<double>(k - 1) + std::min(0.999, std::max(0.001, frac));
      }
      core::SonarFreeAreaCalculator::Params sp =
          config.features.sources[static_cast<std::size_t>(sonar_index)].sonar;
      sp.transducers = core::carmenSonarRing(rec, sonar_min, sonar_max);
      pipeline->addReading(static_cast<std::size_t>(sonar_index), clock,
                           core::SonarFreeAreaCalculator(sp).compute(rec.ranges));
      ++rep.sonar_readings;
    }
  };

  rep.scans.reserve(front.size());
  core::CarmenScan scan;
  for (std::size_t k = 0; k < front.size(); ++k) {
    feedSonarBefore(k);
    core::toScanView(*front[k], 0.0, range_max, &scan);
    const core::LaserFreeArea reading = laser.compute(scan.view);
    if (reading.usable && rep.range_max == 0.0) rep.range_max = reading.max_range;
    pipeline->addReading(static_cast<std::size_t>(laser_index), static_cast<double>(k), reading);
    rep.scans.push_back({front[k]->timestamp, front[k]->pose, reading.usable});
    if (progress && (k % 64 == 0 || k + 1 == front.size())) progress(k + 1, front.size());
  }
  feedSonarBefore(front.size());
  if (report) *report = std::move(rep);
  return true;
}

// ---------------------------------------------------------------------------------------------

namespace {

bool openForWriting(const std::string& path, std::ofstream* out, std::string* error) {
  out->open(path, std::ios::trunc);
  if (!*out) {
    if (error) *error = "cannot write " + path;
    return false;
  }
  return true;
}

bool closeWritten(const std::string& path, std::ofstream* out, std::string* error) {
  out->close();
  if (!*out) {
    if (error) *error = "error writing " + path;
    return false;
  }
  return true;
}

std::string formatNumber(double v, const char* format) {
  char buf[64];
  std::snprintf(buf, sizeof buf, format, v);
  return buf;
}

std::string trim(const std::string& s) {
  const std::size_t b = s.find_first_not_of(" \t\r\n");
  if (b == std::string::npos) return "";
  const std::size_t e = s.find_last_not_of(" \t\r\n");
  std::string t = s.substr(b, e - b + 1);
  if (t.size() >= 2 && t.front() == '"' && t.back() == '"') t = t.substr(1, t.size() - 2);
  return t;
}

std::vector<std::string> splitCsv(const std::string& line) {
  std::vector<std::string> fields;
  std::stringstream ss(line);
  std::string f;
  while (std::getline(ss, f, ',')) fields.push_back(trim(f));
  if (!line.empty() && line.back() == ',') fields.push_back("");
  return fields;
}

}  // namespace

bool writeStatesCsv(const std::string& path, const std::vector<double>& stamps, const std::vector<StateEstimate>& states,
                    std::string* error) {
  if (stamps.size() != states.size()) {
    if (error) *error = "internal: " + std::to_string(stamps.size()) + " stamps for " + std::to_string(states.size()) + " states";
    return false;
  }
  std::ofstream out;
  if (!openForWriting(path, &out, error)) return false;
  out << "index,stamp,state_id,posterior\n";
  for (std::size_t t = 0; t < states.size(); ++t)
    out << t << ',' << formatNumber(stamps[t], "%.6f") << ',' << states[t].state_id << ','
        << formatNumber(states[t].posterior, "%.9g") << '\n';
  return closeWritten(path, &out, error);
}

bool writeFeaturesCsv(const std::string& path, const std::vector<std::string>& names, const std::vector<double>& stamps,
                      const std::vector<ObservationRecord>& observations, std::string* error) {
  if (stamps.size() != observations.size()) {
    if (error) *error = "internal: " + std::to_string(stamps.size()) + " stamps for " + std::to_string(observations.size()) + " observations";
    return false;
  }
  std::ofstream out;
  if (!openForWriting(path, &out, error)) return false;
  out << "index,stamp";
  for (const std::string& n : names) out << ',' << n;
  out << '\n';
  for (std::size_t t = 0; t < observations.size(); ++t) {
    out << t << ',' << formatNumber(stamps[t], "%.6f");
    for (Eigen::Index k = 0; k < observations[t].values.size(); ++k) {
      out << ',';
      const double v = observations[t].values[k];
      if (std::isfinite(v)) out << formatNumber(v, "%.17g");
    }
    out << '\n';
  }
  return closeWritten(path, &out, error);
}

bool readLabelsCsv(const std::string& path, std::size_t size, std::vector<std::string>* labels, std::size_t* outside,
                   std::string* error) {
  auto fail = [&](const std::string& why) {
    if (error) *error = path + ": " + why;
    return false;
  };
  std::ifstream in(path);
  if (!in) return fail("cannot open");
  std::string line;
  if (!std::getline(in, line)) return fail("empty file");
  const std::vector<std::string> header = splitCsv(line);
  const auto column = [&](const std::string& name) {
    return static_cast<std::size_t>(std::find(header.begin(), header.end(), name) - header.begin());
  };
  const std::size_t index_col = column("scan_index"), label_col = column("label");
  if (index_col >= header.size() || label_col >= header.size())
    return fail("the header must name the columns scan_index and label");
  std::vector<std::string> out(size);
  std::vector<bool> seen(size, false);
  std::size_t beyond = 0, line_no = 1;
  while (std::getline(in, line)) {
    ++line_no;
    if (trim(line).empty()) continue;
    const std::vector<std::string> f = splitCsv(line);
    if (f.size() <= std::max(index_col, label_col))
      return fail("line " + std::to_string(line_no) + ": " + std::to_string(f.size()) + " fields, the header has " +
                  std::to_string(header.size()));
    const std::string& idx = f[index_col];
    if (idx.empty() || idx.find_first_not_of("0123456789") != std::string::npos || idx.size() > 15)
      return fail("line " + std::to_string(line_no) + ": scan_index '" + idx + "' is not a non-negative integer");
    const std::size_t i = static_cast<std::size_t>(std::stoull(idx));
    if (i >= size) {
      ++beyond;
      continue;
    }
    if (seen[i]) return fail("line " + std::to_string(line_no) + ": scan_index " + idx + " repeated");
    seen[i] = true;
    out[i] = f[label_col];
  }
  *labels = std::move(out);
  if (outside) *outside = beyond;
  return true;
}

}  // namespace tools
}  // namespace topo_em
