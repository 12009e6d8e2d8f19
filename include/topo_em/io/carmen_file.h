// Reading whole CARMEN logs, plain text or gzip (zlib reads both transparently).
#pragma once

#include <cstddef>
#include <map>
#include <string>
#include <utility>
#include <vector>

#include "topo_em/core/carmen.h"

namespace topo_em {
namespace io {

struct CarmenLog {
  std::vector<core::CarmenLaser> lasers;  ///< FLASER, RLASER, ROBOTLASER* in file order
  std::vector<core::CarmenOdom> odometry;
  std::vector<core::CarmenSonar> sonars;
  std::map<std::string, std::string> params;  ///< PARAM name -> value (the last one wins)
  std::size_t lines = 0;                      ///< lines read
  std::size_t ignored = 0;                    ///< comments, blank lines, other messages
  /// Malformed lines: (1-based line number, parseCarmenLine's error). They are skipped.
  std::vector<std::pair<std::size_t, std::string>> errors;

  /// PARAM `name` as a finite number, or `fallback` when absent or not a number.
  double paramAsDouble(const std::string& name, double fallback) const;
};

/// Reads `path` (.log or .log.gz; detected by content, not name) into *log. Returns false
/// with *error (may be null) only when the file cannot be opened or read; malformed lines
/// are listed in log->errors and do not fail the read. Never throws.
bool readCarmenLog(const std::string& path, CarmenLog* log, std::string* error);

}  // namespace io
}  // namespace topo_em
