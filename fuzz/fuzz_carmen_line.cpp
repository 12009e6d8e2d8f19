// libFuzzer target: the CARMEN log parser. The first input byte picks what the rest is:
//   0: one log line for core::parseCarmenLine; an accepted laser or sonar record then goes the
//      offline tool's way (toScanView / carmenSonarRing -> free-area calculators, the ring's
//      cone angle and poses unvalidated, as the log gives them);
//   1: a whole log file, read by io::readCarmenLog;
//   2: the same file gzip-compressed (readCarmenLog must give exactly what it gives for 1);
//   3: the gzip stream cut short at a fuzzer-chosen byte (a log copied while being written).
// For 1 and 2 the reader is checked against the format's definition: lines split at '\n',
// trailing '\r' removed, each line parsed on its own; counts, records, PARAMs and error line
// numbers must all agree. Every log read (1-3) then goes through io::repairCarmenStamps, as the
// offline tool and carmen_to_bag do, whose output stamps must be valid and strictly increasing.
#include <unistd.h>
#include <zlib.h>

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <string>
#include <type_traits>
#include <utility>
#include <variant>
#include <vector>

#include "fuzz_input.h"
#include "topo_em/core/carmen.h"
#include "topo_em/core/free_area.h"
#include "topo_em/io/carmen_file.h"

namespace topo_em {
namespace fuzz {
namespace {

bool finitePose(const core::CarmenPose& p) { return finite(p.x) && finite(p.y) && finite(p.theta); }

bool allFinite(const std::vector<double>& v) {
  for (double d : v)
    if (!finite(d)) return false;
  return true;
}

void checkLaser(const core::CarmenLaser& l) {
  FUZZ_CHECK(allFinite(l.ranges) && allFinite(l.remissions));
  FUZZ_CHECK(finitePose(l.pose) && finitePose(l.odom_pose) && finite(l.timestamp));
  FUZZ_CHECK(finite(l.start_angle) && finite(l.field_of_view) && finite(l.angular_resolution));
  FUZZ_CHECK(finite(l.maximum_range) && finite(l.accuracy));
  const core::CarmenScanGeometry g = core::carmenScanGeometry(l);
  FUZZ_CHECK(finite(g.angle_min) && finite(g.angle_increment));
  core::CarmenScan scan;
  core::toScanView(l, 0.0, 80.0, &scan);
  FUZZ_CHECK(scan.view.size == l.ranges.size() && scan.view.ranges == scan.ranges.data());
  const core::LaserFreeArea reading = core::LaserFreeAreaCalculator().compute(scan.view);
  checkLaserReading(reading, scan.view.size);
}

void checkSonar(const core::CarmenSonar& s) {
  FUZZ_CHECK(s.offsets.size() == s.ranges.size());
  FUZZ_CHECK(allFinite(s.ranges) && finite(s.cone_angle) && finite(s.timestamp));
  for (const core::CarmenPose& p : s.offsets) FUZZ_CHECK(finitePose(p));
  core::SonarFreeAreaCalculator::Params sp;
  sp.transducers = core::carmenSonarRing(s, 0.0, 5.0);
  FUZZ_CHECK(sp.transducers.size() == s.ranges.size());
  const core::SonarFreeAreaCalculator calc(sp);
  const core::SonarFreeArea reading = calc.compute(s.ranges);
  checkReading(reading, s.ranges.size());
  FUZZ_CHECK(finite(calc.maxArea()));
}

void checkLine(const std::string& line) {
  const core::CarmenParseResult r = core::parseCarmenLine(line);
  if (!r.ok) {
    FUZZ_CHECK(!r.error.empty());
    return;
  }
  std::visit(
      [](const auto& rec) {
        using T = std::decay_t<decltype(rec)>;
        if constexpr (std::is_same_v<T, core::CarmenLaser>) {
          checkLaser(rec);
        } else if constexpr (std::is_same_v<T, core::CarmenSonar>) {
          checkSonar(rec);
        } else if constexpr (std::is_same_v<T, core::CarmenOdom>) {
          FUZZ_CHECK(finitePose(rec.pose) && finite(rec.tv) && finite(rec.rv) && finite(rec.timestamp));
        } else if constexpr (std::is_same_v<T, core::CarmenParam>) {
          FUZZ_CHECK(!rec.name.empty() && !rec.value.empty());
        }
      },
      r.record);
}

// The log as the format defines it, parsed line by line.
io::CarmenLog referenceLog(const std::string& text) {
  io::CarmenLog log;
  std::size_t start = 0;
  while (start < text.size()) {
    std::size_t end = text.find('\n', start);
    if (end == std::string::npos) end = text.size();
    std::string line = text.substr(start, end - start);
    start = end + 1;
    ++log.lines;
    while (!line.empty() && line.back() == '\r') line.pop_back();
    core::CarmenParseResult r = core::parseCarmenLine(line);
    if (!r.ok) {
      log.errors.emplace_back(log.lines, r.error);
      continue;
    }
    if (auto* l = std::get_if<core::CarmenLaser>(&r.record)) log.lasers.push_back(*l);
    else if (auto* o = std::get_if<core::CarmenOdom>(&r.record)) log.odometry.push_back(*o);
    else if (auto* s = std::get_if<core::CarmenSonar>(&r.record)) log.sonars.push_back(*s);
    else if (auto* p = std::get_if<core::CarmenParam>(&r.record)) log.params[p->name] = p->value;
    else ++log.ignored;
  }
  return log;
}

void checkSameLog(const io::CarmenLog& a, const io::CarmenLog& b) {
  FUZZ_CHECK(a.lines == b.lines);
  FUZZ_CHECK(a.ignored == b.ignored);
  FUZZ_CHECK(a.errors == b.errors);
  FUZZ_CHECK(a.params == b.params);
  FUZZ_CHECK(a.lasers.size() == b.lasers.size() && a.odometry.size() == b.odometry.size());
  FUZZ_CHECK(a.sonars.size() == b.sonars.size());
  for (std::size_t k = 0; k < a.lasers.size(); ++k) {
    FUZZ_CHECK(a.lasers[k].ranges == b.lasers[k].ranges);
    FUZZ_CHECK(a.lasers[k].timestamp == b.lasers[k].timestamp);
  }
}

// repairCarmenStamps' promise (carmen_file.h): with valid params it succeeds, every record of
// every kind accounted for once, and in file order over all kinds the stamps are valid and
// strictly increasing (by min_step, up to the rounding of stamps near 4e9 s).
void checkRepairedStamps(io::CarmenLog log) {
  const io::CarmenStampParams params;
  const io::CarmenStampReport report = io::repairCarmenStamps(&log, params);
  FUZZ_CHECK(report.ok);
  for (const io::CarmenStampCounts* c : {&report.lasers, &report.odometry, &report.sonars})
    FUZZ_CHECK(c->kept + c->interpolated + c->extrapolated + c->synthesised == c->records);
  FUZZ_CHECK(report.lasers.records == log.lasers.size() && report.odometry.records == log.odometry.size());
  FUZZ_CHECK(report.sonars.records == log.sonars.size());
  std::vector<std::pair<std::size_t, double>> stamps;  // (line, stamp)
  for (std::size_t k = 0; k < log.lasers.size(); ++k) stamps.emplace_back(log.laser_lines[k], log.lasers[k].timestamp);
  for (std::size_t k = 0; k < log.odometry.size(); ++k)
    stamps.emplace_back(log.odometry_lines[k], log.odometry[k].timestamp);
  for (std::size_t k = 0; k < log.sonars.size(); ++k) stamps.emplace_back(log.sonar_lines[k], log.sonars[k].timestamp);
  std::sort(stamps.begin(), stamps.end());
  for (std::size_t k = 0; k < stamps.size(); ++k) {
    const double t = stamps[k].second;
    FUZZ_CHECK(finite(t) && t >= params.min_valid_stamp && t <= params.max_valid_stamp);
    if (k > 0) FUZZ_CHECK(t - stamps[k - 1].second >= 0.5 * params.min_step);
  }
}

std::string gzip(const std::string& text) {
  z_stream z{};
  // windowBits 15 + 16: a gzip header, as `gzip` writes.
  FUZZ_CHECK(deflateInit2(&z, Z_BEST_SPEED, Z_DEFLATED, 15 + 16, 8, Z_DEFAULT_STRATEGY) == Z_OK);
  std::string out(deflateBound(&z, text.size()) + 32, '\0');
  z.next_in = reinterpret_cast<Bytef*>(const_cast<char*>(text.data()));
  z.avail_in = static_cast<uInt>(text.size());
  z.next_out = reinterpret_cast<Bytef*>(&out[0]);
  z.avail_out = static_cast<uInt>(out.size());
  FUZZ_CHECK(deflate(&z, Z_FINISH) == Z_STREAM_END);
  out.resize(z.total_out);
  deflateEnd(&z);
  return out;
}

const std::string& scratchPath() {
  static const std::string path = [] {
    const char* dir = std::getenv("TMPDIR");
    return std::string(dir && *dir ? dir : "/tmp") + "/topo_em_fuzz_carmen_" + std::to_string(getpid()) + ".log";
  }();
  return path;
}

void writeFile(const std::string& bytes) {
  std::FILE* f = std::fopen(scratchPath().c_str(), "wb");
  FUZZ_CHECK(f != nullptr);
  FUZZ_CHECK(std::fwrite(bytes.data(), 1, bytes.size(), f) == bytes.size());
  FUZZ_CHECK(std::fclose(f) == 0);
}

}  // namespace
}  // namespace fuzz
}  // namespace topo_em

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace topo_em;
  using namespace topo_em::fuzz;
  if (size == 0) return 0;
  const int mode = data[0] % 4;
  std::string text(reinterpret_cast<const char*>(data) + 1, size - 1);
  if (mode == 0) {
    checkLine(text);
    return 0;
  }
  std::size_t cut = 0;
  if (mode == 3 && !text.empty()) {  // the last byte says where the compressed stream ends
    cut = static_cast<unsigned char>(text.back());
    text.pop_back();
  }
  if (mode == 1) {
    writeFile(text);
  } else {
    std::string z = gzip(text);
    if (mode == 3) z.resize(z.size() * cut / 256);
    writeFile(z);
  }
  io::CarmenLog log;
  std::string error;
  const bool ok = io::readCarmenLog(scratchPath(), &log, &error);
  if (mode == 3) {
    FUZZ_CHECK(ok || !error.empty());
    if (ok) checkRepairedStamps(log);
    return 0;
  }
  FUZZ_CHECK(ok);
  checkSameLog(log, referenceLog(text));
  checkRepairedStamps(log);
  for (const core::CarmenLaser& l : log.lasers) checkLaser(l);
  for (const core::CarmenSonar& s : log.sonars) checkSonar(s);
  return 0;
}
