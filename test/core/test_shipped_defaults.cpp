// The shipped launch/config/*.yaml against the compiled defaults of the nodelets' parameter
// structs (param_tables.h), which the nodelets started without a file and the offline tool's
// bare --carmen use. The keys are not listed here: a recording source runs the nodelets' own
// readers (readParams) on the default structs and notes, for every key a reader asks for, the
// default it would keep and the file's value. So a key added to a reader, a default changed in
// the code or a value changed in a file shows up without editing this test; keys that differ
// on purpose are listed with the reason, and the list fails when one of them stops differing.
#include <cmath>
#include <filesystem>
#include <map>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <yaml-cpp/yaml.h>

#include "topo_em/param_tables.h"
#include "topo_em/tools/offline_pipeline.h"
#include "../repo_files.h"

namespace {

using topo_em::tools::ConfigSection;
using topo_em::tools::PipelineConfig;

using topo_em::test::repoDir;

std::string str(double v) {
  std::ostringstream ss;
  ss.precision(17);
  ss << v;
  return ss.str();
}
std::string str(int v) { return std::to_string(v); }
std::string str(bool v) { return v ? "true" : "false"; }
std::string str(const std::string& v) { return "\"" + v + "\""; }
template <class T>
std::string str(const std::vector<T>& v) {
  std::string out = "[";
  for (std::size_t k = 0; k < v.size(); ++k) out += (k ? ", " : "") + str(v[k]);
  return out + "]";
}

bool same(double a, double b) { return a == b || std::abs(a - b) <= 1e-12 * std::max(std::abs(a), std::abs(b)); }
template <class T>
bool same(const T& a, const T& b) {
  return a == b;
}
bool same(const std::vector<double>& a, const std::vector<double>& b) {
  if (a.size() != b.size()) return false;
  for (std::size_t k = 0; k < a.size(); ++k)
    if (!same(a[k], b[k])) return false;
  return true;
}

struct Entry {
  std::string code;  ///< the default the reader keeps when the key is not set
  std::string file;  ///< the file's value ("" = not in the file)
  bool in_file = false;
  bool equal = true;
};
using Record = std::map<std::string, Entry>;

// A param_tables.h source over a YAML node that leaves every value at its default and records
// it with the file's. Only the keys that choose what is read next (a sensor's name, type and
// topic, and the sonar ring's transducers: sensor geometry) take the file's value.
class RecordingSource {
 public:
  RecordingSource() = default;
  RecordingSource(YAML::Node node, std::string where, std::shared_ptr<Record> record, bool top = true,
                  bool geometry = false)
      : node_(std::move(node)), where_(std::move(where)), record_(std::move(record)), top_(top), geometry_(geometry) {}

  template <class T>
  bool get(const std::string& key, T* value, std::string* /*error*/) const {
    const bool in_file = node_.IsMap() && node_[key].IsDefined();
    const bool structural = geometry_ || (!top_ && (key == "name" || key == "type" || key == "topic"));
    if (structural) {
      if (in_file) *value = node_[key].as<T>();
      return true;
    }
    Entry& e = (*record_)[name(key)];
    e.code = str(*value);
    if (in_file) {
      const T file = node_[key].as<T>();
      e.in_file = true;
      e.file = str(file);
      e.equal = same(*value, file);
    }
    return true;
  }
  bool has(const std::string& key) const { return node_.IsMap() && node_[key].IsDefined(); }
  RecordingSource member(const std::string& key) const {
    return RecordingSource(has(key) ? node_[key] : YAML::Node(), name(key), record_, false,
                           geometry_ || key == "transducers");
  }
  std::size_t size() const { return node_.IsSequence() ? node_.size() : 0; }
  RecordingSource element(std::size_t k) const {
    return RecordingSource(node_[k], where_ + "[" + std::to_string(k) + "]", record_, false, geometry_);
  }
  bool isDict() const { return node_.IsMap(); }
  const std::string& where() const { return where_; }
  bool lookup(const std::string&, const std::string&, RecordingSource*, std::string* error) const {
    if (error) *error = "the shipped files name no other parameter";
    return false;
  }

 private:
  std::string name(const std::string& key) const { return where_ + (top_ ? "/" : ".") + key; }
  YAML::Node node_;
  std::string where_;
  std::shared_ptr<Record> record_;
  bool top_ = true;
  bool geometry_ = false;
};

template <class Params>
Record record(const std::string& file, const std::string& section) {
  auto rec = std::make_shared<Record>();
  const YAML::Node node = YAML::LoadFile(repoDir() + "/launch/config/" + file);
  Params params;  // the compiled defaults
  std::string error;
  EXPECT_TRUE(topo_em::readParams(RecordingSource(node, section, rec), &params, &error)) << file << ": " << error;
  // Every key of the file was asked for (a key no reader knows would be left unchecked).
  for (const auto& kv : node) {
    const std::string key = section + "/" + kv.first.Scalar();
    const bool read = rec->count(key) || key == "features/sensors";
    EXPECT_TRUE(read) << file << ": " << key << " is read by no reader";
  }
  return *rec;
}

// Keys whose file value is meant to differ from the compiled default, and why.
const std::map<std::string, std::string> kIntended = {
    {"features/publish_on", "\"\" (the code) is the first sensor, which the file names: the same"},
    {"features/sensors[0].max_range",
     "sensor geometry: the demo robot's laser (the simulator's) reaches 30 m; the code assumes a SICK LMS 2xx, 80 m"},
};

void expectAgree(const Record& rec, const std::string& file, int* intended_seen) {
  std::size_t compared = 0;
  for (const auto& [key, e] : rec) {
    if (!e.in_file) continue;
    ++compared;
    const auto why = kIntended.find(key);
    if (why != kIntended.end()) {
      ++*intended_seen;
      EXPECT_FALSE(e.equal) << file << ": " << key << " is listed as intentionally different (" << why->second
                            << ") but the file and the code agree on " << e.code << ": drop it from kIntended";
      continue;
    }
    EXPECT_TRUE(e.equal) << file << ": " << key << " is " << e.file << " in the file but " << e.code
                         << " in the code (param_tables.h / the core structs): make them agree, or list the key "
                            "in kIntended with the reason";
  }
  EXPECT_GT(compared, 5u) << file << ": the recorder compared almost nothing";
}

TEST(ShippedDefaults, LaunchConfigFilesEqualTheCompiledDefaults) {
  int intended = 0;
  const Record features = record<topo_em::FeaturesConfig>("features.yaml", "features");
  const Record mapper = record<topo_em::MapperNodeParams>("mapper.yaml", "mapper");
  const Record localizer = record<topo_em::LocalizerNodeParams>("localizer.yaml", "localizer");
  expectAgree(features, "features.yaml", &intended);
  expectAgree(mapper, "mapper.yaml", &intended);
  expectAgree(localizer, "localizer.yaml", &intended);
  EXPECT_EQ(intended, static_cast<int>(kIntended.size())) << "a kIntended key is not in the files any more";
  // The recorder saw the keys that matter most (so a reader that stopped reading one fails).
  for (const char* key : {"features/features", "features/sensors[0].place_range", "features/min_publish_interval"})
    EXPECT_TRUE(features.count(key) && features.at(key).in_file) << key;
  for (const char* key : {"mapper/em_resolution_fraction", "mapper/sample_size", "mapper/penalty_factor",
                          "mapper/covariance_type"})
    EXPECT_TRUE(mapper.count(key) && mapper.at(key).in_file) << key;
}

// The recorder is not blind: a file value off the default is reported as a difference.
TEST(ShippedDefaults, TheRecorderSeesADifference) {
  auto rec = std::make_shared<Record>();
  topo_em::MapperNodeParams params;
  std::string error;
  ASSERT_TRUE(topo_em::readParams(
      RecordingSource(YAML::Load("{em_resolution_fraction: 0.05, seed: 1, sample_size: independent}"), "mapper", rec),
      &params, &error))
      << error;
  EXPECT_FALSE(rec->at("mapper/em_resolution_fraction").equal);
  EXPECT_EQ(rec->at("mapper/em_resolution_fraction").code, "0.20000000000000001");
  EXPECT_TRUE(rec->at("mapper/seed").equal);
  EXPECT_FALSE(rec->at("mapper/sample_size").equal);
  EXPECT_FALSE(rec->at("mapper/max_states").in_file);
  EXPECT_DOUBLE_EQ(params.online.dynamic_em.em.resolution_fraction, 0.2);  // left at the default
}

PipelineConfig shippedConfig(const std::string& dir) {
  PipelineConfig config;
  std::vector<std::string> warnings;
  std::string error, text;
  for (const auto& [section, file] : {std::make_pair(ConfigSection::kFeatures, "features.yaml"),
                                      std::make_pair(ConfigSection::kMapper, "mapper.yaml"),
                                      std::make_pair(ConfigSection::kLocalizer, "localizer.yaml")}) {
    const std::string path = repoDir() + "/launch/config/" + dir + file;
    EXPECT_TRUE(topo_em::tools::readTextFile(path, &text, &error) &&
                topo_em::tools::parseConfigSection(section, text, &config, &error, &warnings))
        << path << ": " << error;
  }
  for (const std::string& w : warnings) ADD_FAILURE() << dir << ": " << w;
  return config;
}

// `offline --carmen LOG` without parameter files runs the shipped configuration: the same
// features, place cap, feature bounds, window and mapper as with launch/config/*.yaml.
TEST(ShippedDefaults, BareCarmenRunIsTheShippedConfiguration) {
  PipelineConfig bare, shipped = shippedConfig("");
  const topo_em::tools::CarmenOptions options;
  ASSERT_EQ(topo_em::tools::configureForCarmen(options, &bare), "");
  ASSERT_EQ(topo_em::tools::configureForCarmen(options, &shipped), "");
  const auto& b = bare.features;
  const auto& s = shipped.features;
  EXPECT_EQ(b.extractor.features, (std::vector<std::string>{"laser_range_std", "laser_capped_ratio",
                                                            "laser_centroid_distance"}));
  EXPECT_EQ(b.extractor.features, s.extractor.features);
  EXPECT_DOUBLE_EQ(b.extractor.window, 5.0);  // the CARMEN window in scans, both
  EXPECT_DOUBLE_EQ(b.extractor.window, s.extractor.window);
  EXPECT_EQ(b.extractor.min_count, s.extractor.min_count);
  ASSERT_GE(b.sources.size(), 1u);
  EXPECT_EQ(b.sources[0].name, "laser");
  EXPECT_DOUBLE_EQ(b.sources[0].laser.place_range, 20.0);
  EXPECT_DOUBLE_EQ(b.sources[0].laser.place_range, s.sources[0].laser.place_range);
  // Bounds at the place cap: 20 m, 0.5 * 20^2 * pi m^2, whatever the laser's own range.
  EXPECT_DOUBLE_EQ(b.extractor.sensors[0].max_range, 20.0);
  EXPECT_DOUBLE_EQ(b.extractor.sensors[0].max_area, 0.5 * 400.0 * M_PI);
  EXPECT_DOUBLE_EQ(b.extractor.sensors[0].max_range, s.extractor.sensors[0].max_range);
  EXPECT_DOUBLE_EQ(b.extractor.sensors[0].max_area, s.extractor.sensors[0].max_area);
  EXPECT_EQ(b.publish_on, s.publish_on);
  const auto& bm = bare.mapper.online.dynamic_em;
  const auto& sm = shipped.mapper.online.dynamic_em;
  EXPECT_DOUBLE_EQ(bm.em.resolution_fraction, 0.2);
  EXPECT_DOUBLE_EQ(bm.em.resolution_fraction, sm.em.resolution_fraction);
  EXPECT_EQ(bm.sample_size, sm.sample_size);
  EXPECT_DOUBLE_EQ(bm.penalty_factor, sm.penalty_factor);
  EXPECT_EQ(bm.em.covariance_type, sm.em.covariance_type);
  EXPECT_EQ(bare.mapper.refit_period_observations, shipped.mapper.refit_period_observations);
  EXPECT_DOUBLE_EQ(bare.mapper.refit_growth, shipped.mapper.refit_growth);
  EXPECT_DOUBLE_EQ(bare.mapper.refit_max_interval, shipped.mapper.refit_max_interval);
  // Both build a pipeline with the same mapped features and bounds.
  const topo_em::tools::OfflinePipeline pb(bare), ps(shipped);
  ASSERT_TRUE(pb.ok()) << pb.error();
  ASSERT_TRUE(ps.ok()) << ps.error();
  EXPECT_EQ(pb.featureNames(), ps.featureNames());
  EXPECT_EQ(pb.featureLower(), ps.featureLower());
  EXPECT_EQ(pb.featureUpper(), ps.featureUpper());
}

// The presets still load without a warning: the paper's (its own features, no place cap,
// plain BIC with penalty_factor 20) and every robot's features file.
TEST(ShippedDefaults, PresetsLoad) {
  const PipelineConfig paper = shippedConfig("paper/");
  EXPECT_EQ(paper.features.extractor.features.size(), 4u);
  EXPECT_DOUBLE_EQ(paper.features.sources.at(0).laser.place_range, 0.0);  // set there, not the default 20
  EXPECT_DOUBLE_EQ(paper.mapper.online.dynamic_em.penalty_factor, 20.0);
  int robots = 0;
  for (const auto& entry : std::filesystem::directory_iterator(repoDir() + "/launch/config/robots")) {
    if (entry.path().extension() != ".yaml") continue;
    ++robots;
    PipelineConfig config;
    std::vector<std::string> warnings;
    std::string error, text;
    ASSERT_TRUE(topo_em::tools::readTextFile(entry.path().string(), &text, &error)) << error;
    ASSERT_TRUE(topo_em::tools::parseConfigSection(ConfigSection::kFeatures, text, &config, &error, &warnings))
        << entry.path() << ": " << error;
    EXPECT_TRUE(warnings.empty()) << entry.path() << ": " << warnings.front();
    EXPECT_EQ(config.features.extractor.validate(), "") << entry.path();
  }
  EXPECT_GE(robots, 5);
}

}  // namespace
