// libFuzzer target: io::mapFromYaml on arbitrary text (fuzz/map_file.dict holds the format's
// keys and YAML's tricky tokens). It must never throw or crash; when it accepts a map, that
// map must pass TopoMap::validate(), and mapToYaml -> mapFromYaml must give it back exactly
// (bit for bit: the format promises a lossless round trip), with mapToYaml a fixed point.
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <string>

#include "fuzz_input.h"
#include "topo_em/core/topo_map.h"
#include "topo_em/io/map_file.h"

namespace topo_em {
namespace fuzz {
namespace {

bool sameBits(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }

bool sameBits(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b) {
  if (a.rows() != b.rows() || a.cols() != b.cols()) return false;
  for (Eigen::Index i = 0; i < a.size(); ++i)
    if (!sameBits(a.data()[i], b.data()[i])) return false;
  return true;
}

void checkSame(const core::TopoMap& a, const core::TopoMap& b) {
  FUZZ_CHECK(a.feature_names == b.feature_names);
  FUZZ_CHECK(a.feature_units == b.feature_units);
  FUZZ_CHECK(a.entropy_mode == b.entropy_mode);
  FUZZ_CHECK(sameBits(a.stamp, b.stamp));
  FUZZ_CHECK(a.report.observations_used == b.report.observations_used);
  FUZZ_CHECK(a.report.em_iterations == b.report.em_iterations);
  FUZZ_CHECK(sameBits(a.report.log_likelihood, b.report.log_likelihood));
  FUZZ_CHECK(sameBits(a.report.delta, b.report.delta));
  FUZZ_CHECK(a.report.converged == b.report.converged);
  FUZZ_CHECK(a.states.size() == b.states.size());
  for (std::size_t j = 0; j < a.states.size(); ++j) {
    const core::MapState &s = a.states[j], &t = b.states[j];
    FUZZ_CHECK(s.id == t.id);
    FUZZ_CHECK(sameBits(s.weight, t.weight));
    FUZZ_CHECK(sameBits(s.observation_count, t.observation_count));
    FUZZ_CHECK(sameBits(s.entropy, t.entropy));
    FUZZ_CHECK(sameBits(s.mean, t.mean));
    FUZZ_CHECK(sameBits(s.covariance, t.covariance));
  }
  FUZZ_CHECK(sameBits(a.transitions, b.transitions));
}

}  // namespace
}  // namespace fuzz
}  // namespace topo_em

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace topo_em;
  const std::string text(reinterpret_cast<const char*>(data), size);
  core::TopoMap map;
  std::string error;
  if (!io::mapFromYaml(text, &map, &error)) {
    FUZZ_CHECK(!error.empty());
    FUZZ_CHECK(map.states.empty() && map.feature_names.empty());  // untouched on failure
    return 0;
  }
  FUZZ_CHECK(error.empty());
  FUZZ_CHECK(map.validate().empty());
  const std::string yaml = io::mapToYaml(map);
  core::TopoMap back;
  if (!io::mapFromYaml(yaml, &back, &error)) {
    std::fprintf(stderr, "round trip refused: %s\n---- written ----\n%s\n", error.c_str(), yaml.c_str());
    FUZZ_CHECK(!"mapFromYaml(mapToYaml(map)) failed");
  }
  fuzz::checkSame(map, back);
  FUZZ_CHECK(io::mapToYaml(back) == yaml);
  return 0;
}
