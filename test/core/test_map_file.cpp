#include "topo_em/io/map_file.h"

#include <dirent.h>
#include <unistd.h>

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <limits>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>

namespace topo_em {
namespace io {
namespace {

using core::MapState;
using core::TopoMap;

std::uint64_t bits(double v) {
  std::uint64_t b;
  std::memcpy(&b, &v, sizeof(b));
  return b;
}

// A finite double from a random bit pattern (any exponent, sign, subnormals included).
double randomDouble(std::mt19937_64* rng) {
  while (true) {
    const std::uint64_t b = (*rng)();
    double v;
    std::memcpy(&v, &b, sizeof(v));
    if (std::isfinite(v)) return v;
  }
}

// A valid map with awkward numbers: 1/3 weights, random-bit means, covariances with entries
// like 1/7 and 1e-310 off the diagonal, -0.0 and random-bit observation counts and entropies.
TopoMap awkwardMap(std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> n01(0.0, 1.0);
  TopoMap map;
  map.feature_names = {"laser_free_area_mean", "null", "", "a: b # c", "caf\xc3\xa9", "true"};
  map.feature_units = {"m^2", "~", "'", "\"", "[", "1.5"};
  const int m = map.numFeatures();
  const int n = 3;
  for (int j = 0; j < n; ++j) {
    MapState s;
    s.id = j == 2 ? std::numeric_limits<std::uint32_t>::max() : static_cast<std::uint32_t>(17 * j);
    s.weight = 1.0 / 3.0;
    s.mean.resize(m);
    for (int k = 0; k < m; ++k) s.mean[k] = randomDouble(&rng);
    s.mean[0] = -0.0;
    s.mean[1] = std::numeric_limits<double>::denorm_min();
    Eigen::MatrixXd l(m, m);
    for (int r = 0; r < m; ++r)
      for (int c = 0; c < m; ++c) l(r, c) = n01(rng) / 7.0;
    Eigen::MatrixXd cov = l * l.transpose() + Eigen::MatrixXd::Identity(m, m) / 3.0;
    cov(0, 1) = cov(1, 0) = 1e-310;
    s.covariance = 0.5 * (cov + cov.transpose());
    s.observation_count = std::abs(randomDouble(&rng));
    s.entropy = randomDouble(&rng);
    map.states.push_back(s);
  }
  map.transitions.resize(n, n);
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < n; ++j) map.transitions(i, j) = std::abs(n01(rng)) + 0.1;
    map.transitions.row(i) /= map.transitions.row(i).sum();
  }
  map.transition_counts = map.transitions * 1234.5678901234567;
  map.report.observations_used = 123456789012ull;
  map.report.em_iterations = 42;
  map.report.log_likelihood = -12345.678901234567;
  map.report.delta = 1e-300;
  map.report.converged = true;
  map.report.autocorrelation_time = 7.123456789012345;
  map.report.effective_observations = 17331364.25;
  map.entropy_mode = "paper";
  map.stamp = 1715242342.123456789;
  return map;
}

void expectBitExact(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b, const std::string& what) {
  ASSERT_EQ(a.rows(), b.rows()) << what;
  ASSERT_EQ(a.cols(), b.cols()) << what;
  for (Eigen::Index k = 0; k < a.size(); ++k) EXPECT_EQ(bits(a.data()[k]), bits(b.data()[k])) << what << " [" << k << "]";
}

void expectSameMap(const TopoMap& a, const TopoMap& b) {
  EXPECT_EQ(a.feature_names, b.feature_names);
  EXPECT_EQ(a.feature_units, b.feature_units);
  EXPECT_EQ(a.entropy_mode, b.entropy_mode);
  EXPECT_EQ(a.covariance_type, b.covariance_type);
  EXPECT_EQ(bits(a.stamp), bits(b.stamp));
  EXPECT_EQ(a.report.observations_used, b.report.observations_used);
  EXPECT_EQ(a.report.em_iterations, b.report.em_iterations);
  EXPECT_EQ(bits(a.report.log_likelihood), bits(b.report.log_likelihood));
  EXPECT_EQ(bits(a.report.delta), bits(b.report.delta));
  EXPECT_EQ(a.report.converged, b.report.converged);
  EXPECT_EQ(bits(a.report.autocorrelation_time), bits(b.report.autocorrelation_time));
  EXPECT_EQ(bits(a.report.effective_observations), bits(b.report.effective_observations));
  ASSERT_EQ(a.states.size(), b.states.size());
  for (std::size_t j = 0; j < a.states.size(); ++j) {
    EXPECT_EQ(a.states[j].id, b.states[j].id);
    EXPECT_EQ(bits(a.states[j].weight), bits(b.states[j].weight));
    EXPECT_EQ(bits(a.states[j].observation_count), bits(b.states[j].observation_count));
    EXPECT_EQ(bits(a.states[j].entropy), bits(b.states[j].entropy));
    expectBitExact(a.states[j].mean, b.states[j].mean, "mean");
    expectBitExact(a.states[j].covariance, b.states[j].covariance, "covariance");
  }
  expectBitExact(a.transitions, b.transitions, "transitions");
  expectBitExact(a.transition_counts, b.transition_counts, "transition_counts");
}

// A fresh directory under TMPDIR (or /tmp), removed with its files at the end of the test.
class TempDir {
 public:
  TempDir() {
    const char* base = std::getenv("TMPDIR");
    std::string tmpl = std::string(base && *base ? base : "/tmp") + "/topo_em_map_file_XXXXXX";
    path_ = ::mkdtemp(&tmpl[0]) ? tmpl : "";
  }
  ~TempDir() {
    for (const std::string& f : files()) std::remove((path_ + "/" + f).c_str());
    ::rmdir(path_.c_str());
  }
  const std::string& path() const { return path_; }
  std::vector<std::string> files() const {
    std::vector<std::string> out;
    if (DIR* d = ::opendir(path_.c_str())) {
      while (const dirent* e = ::readdir(d))
        if (std::strcmp(e->d_name, ".") != 0 && std::strcmp(e->d_name, "..") != 0) out.push_back(e->d_name);
      ::closedir(d);
    }
    return out;
  }

 private:
  std::string path_;
};

std::string readFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

void writeFile(const std::string& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary);
  out << text;
}

// Replaces the first occurrence of `from` (which must exist) in `text`.
std::string replaced(std::string text, const std::string& from, const std::string& to) {
  const std::size_t at = text.find(from);
  EXPECT_NE(at, std::string::npos) << from;
  if (at != std::string::npos) text.replace(at, from.size(), to);
  return text;
}

// A small map whose YAML the corruption tests edit as text.
TopoMap smallMap() {
  TopoMap map;
  map.feature_names = {"a", "b"};
  map.feature_units = {"m", "m"};
  for (std::uint32_t id : {3u, 4u}) {
    MapState s;
    s.id = id;
    s.weight = 0.5;
    s.mean = Eigen::Vector2d(1.0 * id, 2.0);
    s.covariance = Eigen::Matrix2d::Identity();
    s.observation_count = 10;
    s.entropy = -1.5;
    map.states.push_back(s);
  }
  map.transitions = Eigen::Matrix2d::Constant(0.5);
  map.transition_counts.resize(2, 2);
  map.transition_counts << 8.0, 2.0, 0.25, 9.75;
  return map;
}

TEST(MapFile, StringRoundTripIsBitExact) {
  for (std::uint64_t seed = 1; seed <= 20; ++seed) {
    const TopoMap map = awkwardMap(seed);
    ASSERT_EQ(map.validate(), "");
    const std::string text = mapToYaml(map);
    TopoMap back;
    std::string error;
    ASSERT_TRUE(mapFromYaml(text, &back, &error)) << error << "\n" << text;
    expectSameMap(map, back);
    EXPECT_TRUE(std::signbit(back.states[0].mean[0]));  // -0.0 survives
    EXPECT_EQ(mapToYaml(back), text);  // and writing again gives the same text
  }
}

TEST(MapFile, ShortestDecimalsAreWritten) {
  TopoMap map = smallMap();
  map.states[0].mean[0] = 0.1;
  const std::string text = mapToYaml(map);
  EXPECT_NE(text.find("mean: [0.1, 2]"), std::string::npos) << text;
  EXPECT_NE(text.find("version: 2"), std::string::npos);
}

TEST(MapFile, GraphEdgesAreWrittenFromTheCountsAndNotRead) {
  // smallMap: state 3 leaves twice, all to 4 (share 1); state 4 leaves 0.25 times (< 0.5).
  const TopoMap map = smallMap();
  const std::string text = mapToYaml(map);
  EXPECT_NE(text.find("graph_edges:\n  - {from: 3, to: 4, count: 2, share: 1}\ntransitions:"), std::string::npos) << text;
  // Another edge list in the file changes nothing: it is derived.
  TopoMap back;
  std::string error;
  ASSERT_TRUE(mapFromYaml(replaced(text, "{from: 3, to: 4, count: 2, share: 1}", "{from: 4, to: 3}"), &back, &error))
      << error;
  EXPECT_EQ(mapToYaml(back), text);
}

TEST(MapFile, LineageIsNotSaved) {
  TopoMap map = smallMap();
  map.lineage = {{1, 3, 0.5}, {1, 4, 0.5}};
  ASSERT_EQ(map.validate(), "");
  TopoMap back;
  std::string error;
  ASSERT_TRUE(mapFromYaml(mapToYaml(map), &back, &error)) << error;
  EXPECT_TRUE(back.lineage.empty());
}

TEST(MapFile, VersionOneFilesAreRead) {
  // A version-1 file: no transition_counts, no graph_edges.
  std::string text = mapToYaml(smallMap());
  text = replaced(text, "version: 2", "version: 1");
  const std::size_t edges = text.find("graph_edges:");
  const std::size_t trans = text.find("transitions:");
  text.erase(edges, trans - edges);
  text.erase(text.find("transition_counts:"));
  TopoMap back;
  std::string error;
  ASSERT_TRUE(mapFromYaml(text, &back, &error)) << error << "\n" << text;
  EXPECT_EQ(back.numStates(), 2);
  EXPECT_EQ(back.transitions.rows(), 2);
  EXPECT_EQ(back.transition_counts.size(), 0);
}

// Files written before issue 15 have no autocorrelation_time / effective_observations in the
// report: they load, with tau 1 (observations counted independent) and 0 effective observations.
TEST(MapFile, FilesWithoutTheSampleSizeReportAreRead) {
  TopoMap map = smallMap();
  map.report.autocorrelation_time = 4.5;
  map.report.effective_observations = 12.0;
  std::string text = mapToYaml(map);
  ASSERT_NE(text.find("autocorrelation_time: 4.5"), std::string::npos) << text;
  text = replaced(text, "  autocorrelation_time: 4.5\n", "");
  text = replaced(text, "  effective_observations: 12\n", "");
  ASSERT_EQ(text.find("autocorrelation_time"), std::string::npos) << text;
  ASSERT_EQ(text.find("effective_observations"), std::string::npos) << text;
  TopoMap back;
  std::string error;
  ASSERT_TRUE(mapFromYaml(text, &back, &error)) << error << "\n" << text;
  EXPECT_EQ(back.report.autocorrelation_time, 1.0);
  EXPECT_EQ(back.report.effective_observations, 0.0);
  EXPECT_EQ(back.numStates(), 2);
}

TEST(MapFile, CovarianceTypesRoundTripAndATiedMapLoadsIdentically) {
  TempDir dir;
  ASSERT_FALSE(dir.path().empty());
  // A tied map: awkward numbers, every state the same (1e-310 off-diagonal) covariance.
  TopoMap tied = awkwardMap(7);
  for (MapState& s : tied.states) s.covariance = tied.states[1].covariance;
  tied.covariance_type = "tied";
  ASSERT_EQ(tied.validate(), "");
  const std::string path = dir.path() + "/tied.yaml";
  std::string error;
  ASSERT_TRUE(saveMap(tied, path, &error)) << error;
  TopoMap back;
  ASSERT_TRUE(loadMap(path, &back, &error)) << error;
  expectSameMap(tied, back);
  EXPECT_EQ(back.covariance_type, "tied");
  EXPECT_NE(readFile(path).find("\ncovariance_type: \"tied\"\n"), std::string::npos) << readFile(path);
  EXPECT_EQ(mapToYaml(back), readFile(path));  // and writing again gives the same text
  // A diagonal map and the other types, through text.
  TopoMap diagonal = awkwardMap(8);
  for (MapState& s : diagonal.states) s.covariance = Eigen::MatrixXd(s.covariance.diagonal().asDiagonal());
  diagonal.covariance_type = "diagonal";
  ASSERT_EQ(diagonal.validate(), "");
  ASSERT_TRUE(mapFromYaml(mapToYaml(diagonal), &back, &error)) << error;
  expectSameMap(diagonal, back);
  TopoMap small = smallMap();  // identity covariances: every type's structure
  for (const char* type : {"full", "diagonal", "tied", "tied_diagonal"}) {
    small.covariance_type = type;
    ASSERT_TRUE(mapFromYaml(mapToYaml(small), &back, &error)) << error;
    EXPECT_EQ(back.covariance_type, type);
  }
}

TEST(MapFile, FilesWithoutCovarianceTypeLoadAsFull) {
  TopoMap map = smallMap();
  map.covariance_type = "tied";
  const std::string text = replaced(mapToYaml(map), "covariance_type: \"tied\"\n", "");
  ASSERT_EQ(text.find("covariance_type"), std::string::npos);
  TopoMap back;
  std::string error;
  ASSERT_TRUE(mapFromYaml(text, &back, &error)) << error;
  EXPECT_EQ(back.covariance_type, "full");
  EXPECT_EQ(TopoMap().covariance_type, "full");
}

TEST(MapFile, NoTransitionsRoundTrip) {
  TopoMap map = smallMap();
  map.transitions.resize(0, 0);
  map.feature_units.clear();
  TopoMap back;
  std::string error;
  ASSERT_TRUE(mapFromYaml(mapToYaml(map), &back, &error)) << error;
  EXPECT_EQ(back.transitions.size(), 0);
  EXPECT_TRUE(back.feature_units.empty());
  TopoMap empty;  // no states, no features: still a valid map
  ASSERT_TRUE(mapFromYaml(mapToYaml(empty), &back, &error)) << error;
  EXPECT_TRUE(back.states.empty());
}

TEST(MapFile, SaveLoadFileRoundTripIsBitExactAndLeavesNoTemporary) {
  TempDir dir;
  ASSERT_FALSE(dir.path().empty());
  const std::string path = dir.path() + "/map.yaml";
  const TopoMap first = awkwardMap(5);
  std::string error;
  ASSERT_TRUE(saveMap(first, path, &error)) << error;
  TopoMap back;
  ASSERT_TRUE(loadMap(path, &back, &error)) << error;
  expectSameMap(first, back);

  // Overwriting replaces the file whole.
  const TopoMap second = awkwardMap(6);
  ASSERT_TRUE(saveMap(second, path, &error)) << error;
  ASSERT_TRUE(loadMap(path, &back, &error)) << error;
  expectSameMap(second, back);
  EXPECT_EQ(dir.files(), std::vector<std::string>{"map.yaml"});
  EXPECT_EQ(readFile(path), mapToYaml(second));
}

TEST(MapFile, FailedSaveKeepsTheOldFile) {
  TempDir dir;
  const std::string path = dir.path() + "/map.yaml";
  std::string error;
  ASSERT_TRUE(saveMap(smallMap(), path, &error)) << error;
  const std::string before = readFile(path);

  TopoMap invalid = smallMap();
  invalid.states[1].weight = 0.9;  // weights sum to 1.4
  EXPECT_FALSE(saveMap(invalid, path, &error));
  EXPECT_NE(error.find("invalid map"), std::string::npos) << error;
  EXPECT_EQ(readFile(path), before);

  invalid = smallMap();
  invalid.states[0].mean[1] = std::numeric_limits<double>::quiet_NaN();
  EXPECT_FALSE(saveMap(invalid, path, &error));
  EXPECT_EQ(readFile(path), before);
  EXPECT_EQ(dir.files(), std::vector<std::string>{"map.yaml"});

  EXPECT_FALSE(saveMap(smallMap(), dir.path() + "/no/such/dir/map.yaml", &error));
  EXPECT_NE(error.find("temporary"), std::string::npos) << error;
  EXPECT_FALSE(saveMap(smallMap(), dir.path(), &error));  // a directory cannot be replaced
  EXPECT_NE(error.find("rename"), std::string::npos) << error;
  EXPECT_EQ(dir.files(), std::vector<std::string>{"map.yaml"});
  EXPECT_FALSE(saveMap(smallMap(), "", &error));
}

// Every rejected text must leave the target exactly as it was.
class Rejects : public ::testing::Test {
 protected:
  void expectRejected(const std::string& text, const std::string& message_part) {
    TopoMap target = sentinel_;
    std::string error;
    EXPECT_FALSE(mapFromYaml(text, &target, &error)) << text;
    EXPECT_FALSE(error.empty());
    if (!message_part.empty()) {
      EXPECT_NE(error.find(message_part), std::string::npos) << "error: " << error;
    }
    EXPECT_EQ(mapToYaml(target), sentinel_text_);
  }

  const TopoMap sentinel_ = awkwardMap(99);
  const std::string sentinel_text_ = mapToYaml(sentinel_);
  const std::string good_ = mapToYaml(smallMap());
};

TEST_F(Rejects, TheGoodTextIsAccepted) {
  TopoMap target;
  std::string error;
  EXPECT_TRUE(mapFromYaml(good_, &target, &error)) << error;
}

TEST_F(Rejects, EveryTruncation) {
  // The text ends with "]]\n" of the flow-style transition counts; any shorter prefix is incomplete.
  ASSERT_EQ(good_.substr(good_.size() - 3), "]]\n");
  for (std::size_t len = 0; len + 1 < good_.size(); ++len) expectRejected(good_.substr(0, len), "");
}

TEST_F(Rejects, Garbage) {
  expectRejected("", "not a topo_em map file");
  expectRejected("just a string", "not a topo_em map file");
  expectRejected("[1, 2, 3]", "not a topo_em map file");
  expectRejected("{a: [1, 2", "not valid YAML");
  const char binary[] = "format: topo_em_map\n\x00\xff\xfe garbage";
  expectRejected(std::string(binary, sizeof(binary) - 1), "");
  expectRejected(std::string(100000, '['), "");  // deep nesting: yaml-cpp's depth guard
  std::mt19937_64 rng(3);
  for (int k = 0; k < 200; ++k) {
    std::string junk(static_cast<std::size_t>(rng() % 300), ' ');
    for (char& c : junk) c = static_cast<char>(rng() % 256);
    expectRejected(junk, "");
  }
  // Random single-byte corruption either leaves a valid map or is rejected cleanly.
  for (int k = 0; k < 300; ++k) {
    std::string text = good_;
    text[rng() % text.size()] = static_cast<char>(rng() % 256);
    TopoMap target = sentinel_;
    std::string error;
    if (mapFromYaml(text, &target, &error)) {
      EXPECT_EQ(target.validate(), "");
    } else {
      EXPECT_EQ(mapToYaml(target), sentinel_text_);
    }
  }
}

TEST_F(Rejects, WrongFormatOrVersion) {
  expectRejected(replaced(good_, "version: 2", "version: 3"), "version 3, this build reads versions 1 to 2");
  expectRejected(replaced(good_, "version: 2", "version: 0"), "version 0, this build reads versions 1 to 2");
  expectRejected(replaced(good_, "version: 2", "version: one"), "version");
  expectRejected(replaced(good_, "format: topo_em_map", "format: other"), "expected 'topo_em_map'");
  expectRejected(replaced(good_, "format: topo_em_map\n", ""), "missing field 'format'");
}

TEST_F(Rejects, MissingFields) {
  for (const char* key : {"version", "feature_names", "feature_units", "entropy_mode", "stamp", "report", "states",
                          "transitions", "transition_counts"}) {
    // drop the line (and, for report, its indented block) that defines key
    std::stringstream in(good_);
    std::string line, out;
    bool skipping = false;
    while (std::getline(in, line)) {
      if (line.rfind(std::string(key) + ":", 0) == 0) {
        skipping = true;
        continue;
      }
      if (skipping && line.rfind(" ", 0) == 0) continue;
      skipping = false;
      out += line + "\n";
    }
    expectRejected(out, std::string("missing field '") + key + "'");
  }
  expectRejected(replaced(good_, "    weight: 0.5\n", ""), "states[0]: missing field 'weight'");
  expectRejected(replaced(good_, "  converged: false\n", ""), "report: missing field 'converged'");
  expectRejected(replaced(good_, "    covariance: [[1, 0], [0, 1]]\n", "    covariance: ~\n"), "covariance");
}

TEST_F(Rejects, WrongSizes) {
  expectRejected(replaced(good_, "mean: [3, 2]", "mean: [3, 2, 1]"), "states[0].mean: has 3 values, expected 2");
  expectRejected(replaced(good_, "covariance: [[1, 0], [0, 1]]", "covariance: [[1, 0], [0, 1], [0, 0]]"),
                 "has 3 rows, expected 2");
  expectRejected(replaced(good_, "covariance: [[1, 0], [0, 1]]", "covariance: [[1, 0], [0]]"),
                 "states[0].covariance[1]: has 1 values");
  expectRejected(replaced(good_, "transitions: [[0.5, 0.5], [0.5, 0.5]]", "transitions: [[1]]"),
                 "transitions: has 1 rows, expected 2");
  expectRejected(replaced(good_, "feature_units: [\"m\", \"m\"]", "feature_units: [\"m\"]"),
                 "feature_units: has 1 entries");
  expectRejected(replaced(good_, "mean: [3, 2]", "mean: 3"), "expected a list of numbers");
}

TEST_F(Rejects, NonFiniteAndMistypedValues) {
  for (const char* bad : {".nan", "nan", "NaN", ".inf", "-.inf", "inf", "1e999", "0x1p2000"})
    expectRejected(replaced(good_, "mean: [3, 2]", std::string("mean: [3, ") + bad + "]"), "not finite");
  expectRejected(replaced(good_, "mean: [3, 2]", "mean: [3, two]"), "states[0].mean[1]: 'two' is not a number");
  expectRejected(replaced(good_, "mean: [3, 2]", "mean: [3, 2.0.1]"), "is not a number");
  expectRejected(replaced(good_, "stamp: 0", "stamp: .nan"), "stamp: value '.nan' is not finite");
  expectRejected(replaced(good_, "id: 3", "id: -3"), "not a non-negative integer");
  expectRejected(replaced(good_, "id: 3", "id: 4294967296"), "out of range");
  expectRejected(replaced(good_, "converged: false", "converged: maybe"), "expected true or false");
  expectRejected(replaced(good_, "mean: [3, 2]", "mean: [3, [2]]"), "expected a number");
}

TEST_F(Rejects, InconsistentMaps) {
  expectRejected(replaced(good_, "covariance: [[1, 0], [0, 1]]", "covariance: [[1, 2], [2, 1]]"),
                 "covariance not symmetric positive definite");
  expectRejected(replaced(good_, "covariance: [[1, 0], [0, 1]]", "covariance: [[1, 0.5], [0, 1]]"),
                 "states[0].covariance: is not symmetric");
  expectRejected(replaced(good_, "id: 4", "id: 3"), "state id 3 appears twice");
  expectRejected(replaced(good_, "\"b\"", "\"a\""), "feature 'a' appears twice");
  expectRejected(replaced(good_, "weight: 0.5", "weight: 0.7"), "weights sum to");
  expectRejected(replaced(good_, "transitions: [[0.5, 0.5]", "transitions: [[0.5, 0.6]"), "transition row 0 sums");
  expectRejected(replaced(good_, "transitions: [[0.5, 0.5]", "transitions: [[1.5, -0.5]"), "non-negative");
  expectRejected(replaced(good_, "transition_counts: [[8, 2]", "transition_counts: [[8, -2]"),
                 "transition_counts not finite and non-negative");
  expectRejected(replaced(good_, "transition_counts: [[8, 2], [0.25, 9.75]]", "transition_counts: [[8]]"),
                 "transition_counts: has 1 rows, expected 2");
}

TEST_F(Rejects, CovarianceTypeUnknownOrNotWhatTheCovariancesAre) {
  const std::string full = "covariance_type: \"full\"";
  expectRejected(replaced(good_, full, "covariance_type: spherical"),
                 "covariance_type is \"spherical\", expected \"full\", \"diagonal\", \"tied\" or \"tied_diagonal\"");
  expectRejected(replaced(good_, full, "covariance_type: [full]"), "covariance_type: expected a string");
  // smallMap's covariances are I and I: diagonal and tied. Break each structure.
  const std::string text = replaced(good_, "covariance: [[1, 0], [0, 1]]", "covariance: [[1, 0.5], [0.5, 1]]");
  TopoMap target;
  std::string error;
  EXPECT_TRUE(mapFromYaml(text, &target, &error)) << error;  // full: any SPD covariances
  expectRejected(replaced(text, full, "covariance_type: diagonal"),
                 "state 3: covariance_type diagonal but the covariance is not diagonal");
  expectRejected(replaced(text, full, "covariance_type: tied"),
                 "state 4: covariance_type tied but its covariance differs from state 3's");
  expectRejected(replaced(replaced(good_, full, "covariance_type: tied_diagonal"), "covariance: [[1, 0], [0, 1]]",
                          "covariance: [[2, 0], [0, 1]]"),
                 "state 4: covariance_type tied_diagonal but its covariance differs from state 3's");
}

TEST_F(Rejects, AliasBombIsRefusedCheaply) {
  // A few hundred bytes that alias into 10^6 values per covariance and 10^3 states.
  std::string text = "format: topo_em_map\nversion: 1\n";
  text += "feature_names: &f [";
  for (int k = 0; k < 1000; ++k) text += (k ? ",x" : "x");
  text += "]\nfeature_units: []\nentropy_mode: paper\nstamp: 0\n";
  text += "report: {observations_used: 0, em_iterations: 0, log_likelihood: 0, delta: 0, converged: false}\n";
  text += "v: &v 1\nrow: &r [";
  for (int k = 0; k < 1000; ++k) text += (k ? ",*v" : "*v");
  text += "]\ncov: &c [";
  for (int k = 0; k < 1000; ++k) text += (k ? ",*r" : "*r");
  text += "]\nstate: &s {id: 0, weight: 1, observation_count: 0, entropy: 0, mean: *r, covariance: *c}\n";
  text += "states: [";
  for (int k = 0; k < 1000; ++k) text += (k ? ",*s" : "*s");
  text += "]\ntransitions: []\n";
  expectRejected(text, "aliases");
}

TEST(MapFile, LoadMapErrors) {
  TempDir dir;
  TopoMap target = smallMap();
  const std::string before = mapToYaml(target);
  std::string error;
  EXPECT_FALSE(loadMap(dir.path() + "/missing.yaml", &target, &error));
  EXPECT_NE(error.find("cannot open"), std::string::npos) << error;
  EXPECT_FALSE(loadMap(dir.path(), &target, &error));  // a directory
  EXPECT_NE(error.find("cannot read"), std::string::npos) << error;
  const std::string corrupt = dir.path() + "/corrupt.yaml";
  writeFile(corrupt, mapToYaml(awkwardMap(1)).substr(0, 200));
  EXPECT_FALSE(loadMap(corrupt, &target, &error));
  EXPECT_NE(error.find(corrupt), std::string::npos) << error;  // names the file
  EXPECT_EQ(mapToYaml(target), before);
  EXPECT_FALSE(mapFromYaml(before, nullptr, &error));
  EXPECT_FALSE(mapFromYaml("x", &target, nullptr));  // error pointer optional
}

TEST(MapFile, CheckCompatible) {
  const TopoMap map = smallMap();  // features a, b
  std::string error;
  EXPECT_TRUE(checkCompatible(map, {"a", "b"}, &error));
  EXPECT_FALSE(checkCompatible(map, {"b", "a"}, &error));
  EXPECT_NE(error.find("another feature set"), std::string::npos) << error;
  EXPECT_NE(error.find("first difference at index 0: 'a' vs 'b'"), std::string::npos) << error;
  EXPECT_FALSE(checkCompatible(map, {"a", "b", "c"}, &error));
  EXPECT_NE(error.find("it has 2 features [a, b], expected 3 [a, b, c]"), std::string::npos) << error;
  EXPECT_FALSE(checkCompatible(map, {}, nullptr));
}

}  // namespace
}  // namespace io
}  // namespace topo_em
