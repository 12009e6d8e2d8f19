// Reading whole CARMEN logs, plain text or gzip (zlib reads both transparently), and making
// their timestamps usable (repairCarmenStamps).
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
  /// 1-based line numbers of the records, one per element of lasers / odometry / sonars: the
  /// file's interleaving of the kinds, which the per-kind vectors lose. readCarmenLog fills them;
  /// a log built in code may leave them empty (repairCarmenStamps then treats each kind alone).
  std::vector<std::size_t> laser_lines;
  std::vector<std::size_t> odometry_lines;
  std::vector<std::size_t> sonar_lines;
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
/// are listed in log->errors and do not fail the read. Never throws. The timestamps are the
/// file's, unrepaired.
bool readCarmenLog(const std::string& path, CarmenLog* log, std::string* error);

// ---------------------------------------------------------------------------------------------
// Timestamps
//
// The public logs' ipc timestamps range from fine to useless (measured on the 11 logs of
// shared/data/carmen, see the README): most have a zero-stamped ODOM after every FLASER, runs of
// equal stamps (printed with 6 significant digits, so 0.01 s steps past 1000 s) and a few records
// out of file order; belgioioso and csail print epoch seconds with 6 digits (one or two values
// for the whole log); infinite-corridor's are wrapped uint32 (4.29497e+09) or garbage; orebro's scans are
// all 0. repairCarmenStamps puts every record of a log on one clock that is strictly increasing
// in file order, across the kinds, so each topic made from it is strictly increasing and the
// topics agree with each other.

struct CarmenStampParams {
  /// A raw stamp is valid when finite and in [min_valid_stamp, max_valid_stamp]: 0 means "not
  /// set" in these logs, and ros::Time holds uint32 seconds [s].
  double min_valid_stamp = 1e-6;
  double max_valid_stamp = 4294967295.0;  ///< [s]
  /// The log's stamps are usable when at least this fraction of its timed records keep their raw
  /// stamp (on the 11 logs: 0.73-0.99 where usable, <= 0.04 where not).
  double min_kept_fraction = 0.5;
  /// When valid stamps disagree with file order, the kept ones are the heaviest non-decreasing
  /// subsequence; a laser record weighs this many odometry or sonar records, because the scans
  /// are the observations and the dense odometry around them interpolates well.
  double laser_weight = 4.0;
  /// Synthesis (unusable stamps): the clock records are the odometry when the log has at least
  /// min_odometry_per_scan ODOM records per laser record (a real odometry stream), else the lasers
  /// (else the sonars). Defaults: the median over the 7 logs with usable stamps of the ODOM rate
  /// (4.9-16.5 Hz, median 6.4) and of the key-scan period of a corrected log (1.6-5.0 s, median 3.1).
  double odometry_rate = 6.4;  ///< [Hz]
  double scan_rate = 0.32;     ///< lasers or sonars as the clock [Hz]
  double min_odometry_per_scan = 2.0;
  /// Consecutive records (file order, all kinds) end at least this far apart; it also keeps
  /// stamps distinct after ros::Time's rounding to nanoseconds [s].
  double min_step = 1e-6;

  /// "" or what is wrong.
  std::string validate() const;
};

/// What happened to the stamps of one record kind. kept + interpolated + extrapolated +
/// synthesised = records; nudged counts those of them moved by min_step.
struct CarmenStampCounts {
  std::size_t records = 0;
  std::size_t invalid = 0;       ///< raw stamp not finite or outside [min_valid, max_valid]
  std::size_t out_of_order = 0;  ///< valid raw stamp against file order (not in the kept subsequence)
  std::size_t duplicates = 0;    ///< in order but equal to the previous kept stamp of the same kind
  std::size_t kept = 0;          ///< raw stamp kept
  std::size_t interpolated = 0;  ///< linearly between the kept neighbours, by position in file order
  std::size_t extrapolated = 0;  ///< before the first or after the last kept record, at the log's record period
  std::size_t synthesised = 0;   ///< unusable log: from file order at the nominal rate
  std::size_t nudged = 0;        ///< moved to the previous record's stamp + min_step (equal stamps of two kinds)
};

struct CarmenStampReport {
  bool ok = false;
  std::string error;         ///< why not ok (invalid params); the log is then untouched
  bool interleaved = true;   ///< the records' line numbers gave one file order over all kinds
  bool synthesised = false;  ///< the stamps were unusable and were synthesised
  double kept_fraction = 0.0;  ///< raw stamps kept / records, before deciding [0, 1]
  std::string clock;         ///< synthesised: "odometry", "laser" or "sonar" records at clock_rate
  double clock_rate = 0.0;   ///< [Hz]
  CarmenStampCounts lasers, odometry, sonars;

  CarmenStampCounts total() const;
  /// One line, e.g. "stamps kept: 15451 records; kept 11223, interpolated 4228, extrapolated 0, ...".
  std::string summary() const;
};

/// Rewrites every timestamp of *log (lasers, odometry, sonars) so that, in file order (the line
/// numbers) over all kinds, they are valid and increase by at least params.min_step. Usable
/// stamps (CarmenStampParams::min_kept_fraction) are kept where they are valid, in file order
/// and not a repeat of their kind's previous stamp; the others are interpolated between the kept
/// neighbours by position (one bad stamp between two kept ones: their midpoint). Unusable stamps
/// are all replaced: clock record j at (j + 1) / rate, the other records evenly between their
/// neighbouring clock records. Where two records meet (equal stamps of two kinds), the later one
/// moves min_step forward, except a scan after another kind's record: that record moves back.
/// Without line numbers for every non-empty kind, each kind is repaired on its own
/// (interleaved = false). Never throws.
CarmenStampReport repairCarmenStamps(CarmenLog* log, const CarmenStampParams& params = CarmenStampParams());

}  // namespace io
}  // namespace topo_em
