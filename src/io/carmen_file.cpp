#include "topo_em/io/carmen_file.h"

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <sstream>
#include <type_traits>
#include <variant>
#include <vector>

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

  auto takeLine = [&](std::string* line) {
    ++log->lines;
    while (!line->empty() && line->back() == '\r') line->pop_back();
    core::CarmenParseResult r = core::parseCarmenLine(*line);
    line->clear();
    if (!r.ok) {
      log->errors.emplace_back(log->lines, r.error);
      return;
    }
    std::visit(
        [&](auto&& rec) {
          using T = std::decay_t<decltype(rec)>;
          if constexpr (std::is_same_v<T, core::CarmenLaser>) {
            log->lasers.push_back(std::move(rec));
            log->laser_lines.push_back(log->lines);
          } else if constexpr (std::is_same_v<T, core::CarmenOdom>) {
            log->odometry.push_back(std::move(rec));
            log->odometry_lines.push_back(log->lines);
          } else if constexpr (std::is_same_v<T, core::CarmenSonar>) {
            log->sonars.push_back(std::move(rec));
            log->sonar_lines.push_back(log->lines);
          } else if constexpr (std::is_same_v<T, core::CarmenParam>) {
            log->params[rec.name] = rec.value;
          } else {
            ++log->ignored;
          }
        },
        r.record);
  };

  // gzread and our own split at '\n', not gzgets: gzgets returns a C string, so a NUL byte in a
  // corrupt line cut the line there and glued the next line onto it (one record lost, every
  // later error reported one line early). A NUL now stays in its line, which then fails to parse.
  std::string line;
  std::vector<char> buffer(1 << 16);
  while (true) {
    const int got = gzread(f, buffer.data(), static_cast<unsigned>(buffer.size()));
    if (got <= 0) break;
    const char* p = buffer.data();
    const char* const end = p + got;
    while (p < end) {
      const char* nl = static_cast<const char*>(std::memchr(p, '\n', static_cast<std::size_t>(end - p)));
      if (!nl) {
        line.append(p, end);
        break;
      }
      line.append(p, nl);
      takeLine(&line);
      p = nl + 1;
    }
  }
  if (!line.empty()) takeLine(&line);  // the last line had no '\n'
  int errnum = Z_OK;
  const char* zmsg = gzerror(f, &errnum);
  const std::string zerror = zmsg ? zmsg : "";
  gzclose(f);
  // A truncated gzip stream reads as far as it goes; say so rather than pretend it is whole.
  if (errnum != Z_OK && errnum != Z_STREAM_END) return fail("read error: " + zerror);
  return true;
}

// ---------------------------------------------------------------------------------------------
// Timestamps

std::string CarmenStampParams::validate() const {
  if (!(std::isfinite(min_valid_stamp) && min_valid_stamp > 0.0)) return "min_valid_stamp must be positive";
  if (!(std::isfinite(max_valid_stamp) && max_valid_stamp > min_valid_stamp))
    return "max_valid_stamp must be finite and above min_valid_stamp";
  if (!(min_kept_fraction >= 0.0 && min_kept_fraction <= 1.0)) return "min_kept_fraction must be in [0, 1]";
  if (!(std::isfinite(laser_weight) && laser_weight > 0.0)) return "laser_weight must be positive";
  if (!(std::isfinite(odometry_rate) && odometry_rate > 0.0)) return "odometry_rate must be positive [Hz]";
  if (!(std::isfinite(scan_rate) && scan_rate > 0.0)) return "scan_rate must be positive [Hz]";
  if (!(std::isfinite(min_odometry_per_scan) && min_odometry_per_scan >= 0.0))
    return "min_odometry_per_scan must be >= 0";
  if (!(std::isfinite(min_step) && min_step > 0.0 && min_step < 1.0)) return "min_step must be in (0, 1) s";
  // Synthesis puts the first clock record one period after 0.
  if (min_valid_stamp > 1.0 / std::max(odometry_rate, scan_rate))
    return "odometry_rate and scan_rate must be at most 1 / min_valid_stamp";
  return "";
}

CarmenStampCounts CarmenStampReport::total() const {
  CarmenStampCounts t;
  for (const CarmenStampCounts* c : {&lasers, &odometry, &sonars}) {
    t.records += c->records;
    t.invalid += c->invalid;
    t.out_of_order += c->out_of_order;
    t.duplicates += c->duplicates;
    t.kept += c->kept;
    t.interpolated += c->interpolated;
    t.extrapolated += c->extrapolated;
    t.synthesised += c->synthesised;
    t.nudged += c->nudged;
  }
  return t;
}

std::string CarmenStampReport::summary() const {
  if (!ok) return "stamps untouched: " + error;
  const CarmenStampCounts t = total();
  std::ostringstream s;
  s << (synthesised ? "stamps synthesised" : "stamps kept") << ": " << t.records << " records";
  if (synthesised) {
    const auto usable = static_cast<std::size_t>(std::llround(kept_fraction * static_cast<double>(t.records)));
    s << " (only " << usable << " raw stamps usable), clock: " << clock << " records at " << clock_rate
      << " Hz, the others evenly between";
  }
  s << "; kept " << t.kept << ", interpolated " << t.interpolated << ", extrapolated " << t.extrapolated
    << ", synthesised " << t.synthesised << ", nudged " << t.nudged << "; raw: invalid " << t.invalid
    << ", out of order " << t.out_of_order << ", repeated " << t.duplicates << "; lasers: kept " << lasers.kept
    << ", interpolated " << lasers.interpolated << ", extrapolated " << lasers.extrapolated << ", synthesised "
    << lasers.synthesised << ", nudged " << lasers.nudged;
  if (!interleaved) s << "; no line numbers: each kind on its own clock";
  return s.str();
}

namespace {

enum class Kind { kLaser, kOdometry, kSonar };

const char* kindName(Kind k) {
  switch (k) {
    case Kind::kLaser: return "laser";
    case Kind::kOdometry: return "odometry";
    case Kind::kSonar: return "sonar";
  }
  return "";
}

struct TimedRecord {
  Kind kind;
  std::size_t line;  // 1-based; 0 when unknown
  double* stamp;     // the record's timestamp, rewritten in place
  double raw;
};

CarmenStampCounts& countsOf(CarmenStampReport* report, Kind k) {
  return k == Kind::kLaser ? report->lasers : k == Kind::kOdometry ? report->odometry : report->sonars;
}

bool validStamp(double t, const CarmenStampParams& p) {
  return std::isfinite(t) && t >= p.min_valid_stamp && t <= p.max_valid_stamp;
}

// Positions (ascending) of a heaviest non-decreasing subsequence of the stamps at `candidates`:
// a Fenwick tree over the stamps' ranks keeps, per rank prefix, the heaviest chain ending at a
// stamp of at most that rank. O(n log n); ties go to the chain found first.
std::vector<std::size_t> heaviestNonDecreasing(const std::vector<TimedRecord>& seq,
                                               const std::vector<std::size_t>& candidates,
                                               const CarmenStampParams& params) {
  const std::size_t n = candidates.size();
  if (n == 0) return {};
  std::vector<double> values(n);
  for (std::size_t k = 0; k < n; ++k) values[k] = seq[candidates[k]].raw;
  std::vector<double> sorted = values;
  std::sort(sorted.begin(), sorted.end());
  sorted.erase(std::unique(sorted.begin(), sorted.end()), sorted.end());
  struct Best {
    double weight = 0.0;
    std::ptrdiff_t at = -1;  // index into candidates
  };
  std::vector<Best> tree(sorted.size() + 1);
  std::vector<double> chain(n);
  std::vector<std::ptrdiff_t> previous(n, -1);
  std::ptrdiff_t end = -1;
  for (std::size_t k = 0; k < n; ++k) {
    const std::size_t rank =
        static_cast<std::size_t>(std::lower_bound(sorted.begin(), sorted.end(), values[k]) - sorted.begin()) + 1;
    Best before;
    for (std::size_t j = rank; j > 0; j -= j & (~j + 1))
      if (tree[j].weight > before.weight) before = tree[j];
    const double w = seq[candidates[k]].kind == Kind::kLaser ? params.laser_weight : 1.0;
    chain[k] = before.weight + w;
    previous[k] = before.at;
    for (std::size_t j = rank; j < tree.size(); j += j & (~j + 1))
      if (chain[k] > tree[j].weight) tree[j] = {chain[k], static_cast<std::ptrdiff_t>(k)};
    if (end < 0 || chain[k] > chain[static_cast<std::size_t>(end)]) end = static_cast<std::ptrdiff_t>(k);
  }
  std::vector<std::size_t> out;
  for (std::ptrdiff_t k = end; k >= 0; k = previous[static_cast<std::size_t>(k)])
    out.push_back(candidates[static_cast<std::size_t>(k)]);
  std::reverse(out.begin(), out.end());
  return out;
}

// Fills value[i] of every non-anchor record from the anchors: linearly by position between two
// anchors, at `period` per record before the first and after the last one (squeezed to stay in
// the valid range). Returns, per record, whether it was extrapolated.
std::vector<bool> fillFromAnchors(const std::vector<std::size_t>& anchors, double period, const CarmenStampParams& p,
                                  std::vector<double>* value) {
  const std::size_t n = value->size();
  std::vector<bool> extrapolated(n, false);
  std::vector<double>& v = *value;
  const std::size_t first = anchors.front(), last = anchors.back();
  const double lead_step =
      std::min(period, (v[first] - p.min_valid_stamp) / static_cast<double>(first + 1));
  for (std::size_t i = 0; i < first; ++i) {
    v[i] = v[first] - static_cast<double>(first - i) * lead_step;
    extrapolated[i] = true;
  }
  for (std::size_t k = 0; k + 1 < anchors.size(); ++k) {
    const std::size_t a = anchors[k], b = anchors[k + 1];
    const double span = static_cast<double>(b - a);
    for (std::size_t i = a + 1; i < b; ++i) v[i] = v[a] + (v[b] - v[a]) * (static_cast<double>(i - a) / span);
  }
  const double trail_step =
      std::min(period, (p.max_valid_stamp - v[last]) / static_cast<double>(n - last));
  for (std::size_t i = last + 1; i < n; ++i) {
    v[i] = v[last] + static_cast<double>(i - last) * trail_step;
    extrapolated[i] = true;
  }
  return extrapolated;
}

// Repairs (or synthesises) the stamps of one sequence of records in file order. `clock` and
// `clock_rate`: the records and rate that synthesis would use.
void repairSequence(const std::vector<TimedRecord>& seq, Kind clock, double clock_rate, const CarmenStampParams& p,
                    CarmenStampReport* report, std::size_t* usable_total) {
  const std::size_t n = seq.size();
  if (n == 0) return;
  std::vector<std::size_t> candidates;
  for (std::size_t i = 0; i < n; ++i) {
    ++countsOf(report, seq[i].kind).records;
    if (validStamp(seq[i].raw, p)) candidates.push_back(i);
    else ++countsOf(report, seq[i].kind).invalid;
  }
  const std::vector<std::size_t> chain = heaviestNonDecreasing(seq, candidates, p);
  std::vector<bool> in_chain(n, false);
  for (std::size_t i : chain) in_chain[i] = true;
  for (std::size_t i : candidates)
    if (!in_chain[i]) ++countsOf(report, seq[i].kind).out_of_order;
  // A repeat within a kind is a quantised or re-sent stamp: the first of the run keeps it, the
  // others spread towards the next kept stamp.
  std::vector<std::size_t> anchors;
  double last_of_kind[3];
  bool has_last[3] = {false, false, false};
  for (std::size_t i : chain) {
    const int k = static_cast<int>(seq[i].kind);
    if (has_last[k] && seq[i].raw <= last_of_kind[k]) {
      ++countsOf(report, seq[i].kind).duplicates;
      continue;
    }
    last_of_kind[k] = seq[i].raw;
    has_last[k] = true;
    anchors.push_back(i);
  }
  *usable_total += anchors.size();

  std::vector<double> value(n, 0.0);
  const bool usable = !anchors.empty() && static_cast<double>(anchors.size()) >=
                                              p.min_kept_fraction * static_cast<double>(n);
  double period = 1.0 / clock_rate;
  if (usable) {
    for (std::size_t i : anchors) value[i] = seq[i].raw;
    const std::size_t a = anchors.front(), b = anchors.back();
    // The log's own record period, for the records beyond the first and the last kept stamp.
    if (b > a && value[b] > value[a]) period = (value[b] - value[a]) / static_cast<double>(b - a);
  } else {
    anchors.clear();
    for (std::size_t i = 0; i < n; ++i)
      if (seq[i].kind == clock) {
        value[i] = static_cast<double>(anchors.size() + 1) / clock_rate;
        anchors.push_back(i);
      }
    report->synthesised = true;
    report->clock = report->clock.empty() ? kindName(clock) : report->clock + "+" + kindName(clock);
    report->clock_rate = clock_rate;
  }
  const std::vector<bool> extrapolated = fillFromAnchors(anchors, period, p, &value);
  // Strictly increasing in file order, by min_step where two records meet (mostly the ODOM that
  // corrected logs write just before each FLASER, with the scan's stamp). Moving that record back
  // rather than the scan forward keeps the scan's stamp as logged.
  std::vector<bool> nudged(n, false);
  for (std::size_t i = 1; i < n; ++i) {
    if (value[i] >= value[i - 1] + p.min_step) continue;
    const double floor = i >= 2 ? value[i - 2] + p.min_step : p.min_valid_stamp;
    if (seq[i].kind == Kind::kLaser && seq[i - 1].kind != Kind::kLaser && value[i] - p.min_step >= floor) {
      value[i - 1] = value[i] - p.min_step;
      nudged[i - 1] = true;
    } else {
      value[i] = value[i - 1] + p.min_step;
      nudged[i] = true;
    }
  }
  std::vector<bool> is_anchor(n, false);
  for (std::size_t i : anchors) is_anchor[i] = true;
  for (std::size_t i = 0; i < n; ++i) {
    CarmenStampCounts& c = countsOf(report, seq[i].kind);
    if (!usable) ++c.synthesised;
    else if (is_anchor[i]) ++c.kept;
    else if (extrapolated[i]) ++c.extrapolated;
    else ++c.interpolated;
    if (nudged[i]) ++c.nudged;
    *seq[i].stamp = value[i];
  }
}

}  // namespace

CarmenStampReport repairCarmenStamps(CarmenLog* log, const CarmenStampParams& params) {
  CarmenStampReport report;
  report.error = params.validate();
  if (!report.error.empty()) return report;
  if (!log) {
    report.error = "no log given";
    return report;
  }
  report.ok = true;

  auto lines_match = [](std::size_t records, std::size_t lines) { return records == 0 || records == lines; };
  const std::size_t kinds_present =
      (log->lasers.empty() ? 0 : 1) + (log->odometry.empty() ? 0 : 1) + (log->sonars.empty() ? 0 : 1);
  report.interleaved = kinds_present <= 1 || (lines_match(log->lasers.size(), log->laser_lines.size()) &&
                                              lines_match(log->odometry.size(), log->odometry_lines.size()) &&
                                              lines_match(log->sonars.size(), log->sonar_lines.size()));
  std::vector<TimedRecord> lasers, odometry, sonars;
  auto line_at = [](const std::vector<std::size_t>& lines, std::size_t k) { return k < lines.size() ? lines[k] : 0; };
  for (std::size_t k = 0; k < log->lasers.size(); ++k)
    lasers.push_back({Kind::kLaser, line_at(log->laser_lines, k), &log->lasers[k].timestamp, log->lasers[k].timestamp});
  for (std::size_t k = 0; k < log->odometry.size(); ++k)
    odometry.push_back(
        {Kind::kOdometry, line_at(log->odometry_lines, k), &log->odometry[k].timestamp, log->odometry[k].timestamp});
  for (std::size_t k = 0; k < log->sonars.size(); ++k)
    sonars.push_back({Kind::kSonar, line_at(log->sonar_lines, k), &log->sonars[k].timestamp, log->sonars[k].timestamp});

  const std::size_t records = lasers.size() + odometry.size() + sonars.size();
  std::size_t usable = 0;
  if (report.interleaved) {
    std::vector<TimedRecord> seq;
    seq.reserve(records);
    for (const auto* part : {&lasers, &odometry, &sonars}) seq.insert(seq.end(), part->begin(), part->end());
    std::stable_sort(seq.begin(), seq.end(),
                     [](const TimedRecord& a, const TimedRecord& b) { return a.line < b.line; });
    // A corrected log keeps one scan in 5-90 ODOM records, so a real odometry stream is the
    // steadiest clock; orebro's one ODOM per scan is not one.
    Kind clock = Kind::kSonar;
    if (!odometry.empty() &&
        static_cast<double>(odometry.size()) >= params.min_odometry_per_scan * static_cast<double>(lasers.size()))
      clock = Kind::kOdometry;
    else if (!lasers.empty())
      clock = Kind::kLaser;
    repairSequence(seq, clock, clock == Kind::kOdometry ? params.odometry_rate : params.scan_rate, params, &report,
                   &usable);
  } else {
    repairSequence(lasers, Kind::kLaser, params.scan_rate, params, &report, &usable);
    repairSequence(odometry, Kind::kOdometry, params.odometry_rate, params, &report, &usable);
    repairSequence(sonars, Kind::kSonar, params.scan_rate, params, &report, &usable);
  }
  report.kept_fraction = records > 0 ? static_cast<double>(usable) / static_cast<double>(records) : 0.0;
  return report;
}

}  // namespace io
}  // namespace topo_em
