#include "topo_em/io/carmen_file.h"

#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <type_traits>
#include <variant>

#include <zlib.h>

namespace topo_em {
namespace io {

double CarmenLog::paramAsDouble(const std::string& name, double fallback) const {
  const auto it = params.find(name);
  if (it == params.end() || it->second.empty()) return fallback;
  char* end = nullptr;
  const double v = std::strtod(it->second.c_str(), &end);
  if (end != it->second.c_str() + it->second.size() || !std::isfinite(v)) return fallback;
  return v;
}

bool readCarmenLog(const std::string& path, CarmenLog* log, std::string* error) {
  auto fail = [&](const std::string& why) {
    if (error) *error = path + ": " + why;
    return false;
  };
  if (!log) return fail("no output log given");
  *log = CarmenLog();
  // gzopen reads uncompressed files transparently, so one path serves .log and .log.gz.
  gzFile f = gzopen(path.c_str(), "rb");
  if (!f) return fail(std::string("cannot open: ") + std::strerror(errno));
  gzbuffer(f, 1 << 17);

  std::string line;
  char buffer[1 << 14];
  bool reading = true;
  while (reading) {
    line.clear();
    // A line may be longer than the buffer (a 361-beam ROBOTLASER1 is ~4 kB, but be safe).
    while (true) {
      if (!gzgets(f, buffer, sizeof(buffer))) {
        reading = false;
        break;
      }
      line += buffer;
      if (!line.empty() && line.back() == '\n') break;
    }
    if (!reading && line.empty()) break;
    ++log->lines;
    while (!line.empty() && (line.back() == '\n' || line.back() == '\r')) line.pop_back();
    core::CarmenParseResult r = core::parseCarmenLine(line);
    if (!r.ok) {
      log->errors.emplace_back(log->lines, r.error);
      continue;
    }
    std::visit(
        [&](auto&& rec) {
          using T = std::decay_t<decltype(rec)>;
          if constexpr (std::is_same_v<T, core::CarmenLaser>) {
            log->lasers.push_back(std::move(rec));
          } else if constexpr (std::is_same_v<T, core::CarmenOdom>) {
            log->odometry.push_back(std::move(rec));
          } else if constexpr (std::is_same_v<T, core::CarmenSonar>) {
            log->sonars.push_back(std::move(rec));
          } else if constexpr (std::is_same_v<T, core::CarmenParam>) {
            log->params[rec.name] = rec.value;
          } else {
            ++log->ignored;
          }
        },
        r.record);
  }
  int errnum = Z_OK;
  const char* zmsg = gzerror(f, &errnum);
  const std::string zerror = zmsg ? zmsg : "";
  gzclose(f);
  // A truncated gzip stream reads as far as it goes; say so rather than pretend it is whole.
  if (errnum != Z_OK && errnum != Z_STREAM_END) return fail("read error: " + zerror);
  return true;
}

}  // namespace io
}  // namespace topo_em
