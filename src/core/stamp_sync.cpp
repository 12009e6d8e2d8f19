#include "topo_em/core/stamp_sync.h"

#include <algorithm>
#include <cmath>
#include <iterator>
#include <limits>

namespace topo_em {
namespace core {

namespace {
constexpr double kNone = -std::numeric_limits<double>::infinity();
bool finiteNonNegative(double v) { return v >= 0.0 && std::isfinite(v); }
}  // namespace

std::string StampSync::Params::validate() const {
  if (!finiteNonNegative(slop)) return "sync_slop must be finite and >= 0 s";
  if (!finiteNonNegative(wall_timeout)) return "sync_timeout must be finite and >= 0 s";
  if (!finiteNonNegative(time_reset_threshold)) return "time_reset_threshold must be finite and >= 0 s";
  return "";
}

StampSync::StampSync(const Params& params, std::size_t num_sensors, std::size_t publish_sensor)
    : params_(params), num_sensors_(num_sensors), publish_sensor_(publish_sensor) {
  counters_.late.assign(num_sensors_, 0);
  clearTimeline();
}

void StampSync::clearTimeline() {
  newest_.assign(num_sensors_, kNone);
  clock_ = kNone;
  have_released_ = false;
}

bool StampSync::due(const Entry& e, double wall) const {
  // Each sensor delivers in stamp order: one that has delivered a reading stamped at or after
  // e has delivered everything of its own that sorts before e.
  bool complete = true;
  for (std::size_t j = 0; j < num_sensors_ && complete; ++j) complete = j == e.sensor || newest_[j] >= e.stamp;
  if (complete) return true;
  // Otherwise the slop, in stamp time and in wall time both: a burst (a player catching up, a
  // stalled process) delivers one connection's messages ahead of another's within a few ms of
  // wall time, however far apart their stamps.
  return clock_ >= e.stamp + params_.slop && wall >= e.wall + params_.slop;
}

void StampSync::releaseFront(std::vector<Released>* out) {
  Entry& e = buffer_.front();
  Released r;
  r.sensor = e.sensor;
  r.stamp = e.stamp;
  r.reading = e.reading;
  r.tag = e.tag;
  out->push_back(r);
  have_released_ = true;
  released_stamp_ = e.stamp;
  released_rank_ = e.rank;
  buffer_.pop_front();
}

void StampSync::releaseDue(double wall, std::vector<Released>* out) {
  while (!buffer_.empty() && due(buffer_.front(), wall)) releaseFront(out);
}

void StampSync::add(std::size_t sensor, double stamp, double wall, const FreeAreaReading& reading,
                    std::vector<Released>* out, long long tag) {
  if (sensor >= num_sensors_ || !std::isfinite(stamp)) {  // the extractor counts and drops it
    Released r;
    r.sensor = sensor;
    r.stamp = stamp;
    r.reading = reading;
    r.tag = tag;
    out->push_back(r);
    return;
  }
  if (newest_[sensor] != kNone && stamp < newest_[sensor] - params_.time_reset_threshold) {
    // Time went back (a bag loop, a simulator restart): the old timeline's readings go first,
    // in their order; the new one starts from nothing.
    flush(out);
    clearTimeline();
    ++counters_.time_resets;
  }
  const std::size_t rank = sensor == publish_sensor_ ? num_sensors_ : sensor;
  const bool duplicate = stamp == newest_[sensor];  // the extractor ignores and counts it
  newest_[sensor] = std::max(newest_[sensor], stamp);
  clock_ = std::max(clock_, stamp);
  if (have_released_ && before(stamp, rank, released_stamp_, released_rank_)) {
    // Too late to be put in order: handed on now (a duplicate of a released reading is not late).
    if (!duplicate) ++counters_.late[sensor];
    Released r;
    r.sensor = sensor;
    r.stamp = stamp;
    r.reading = reading;
    r.tag = tag;
    r.late = !duplicate;
    out->push_back(r);
    poll(wall, out);
    return;
  }
  // After every entry of an equal key: arrival order among equals (a duplicate stays second).
  auto it = buffer_.end();
  while (it != buffer_.begin() && before(stamp, rank, std::prev(it)->stamp, std::prev(it)->rank)) --it;
  buffer_.insert(it, Entry{stamp, rank, sensor, wall, reading, tag});
  poll(wall, out);
}

void StampSync::poll(double wall, std::vector<Released>* out) {
  if (params_.wall_timeout > 0.0 && std::isfinite(wall)) {
    // The last entry (in release order) whose wall wait ran out: it and all before it go.
    std::size_t expired = 0;
    for (std::size_t k = 0; k < buffer_.size(); ++k) {
      if (buffer_[k].wall + params_.wall_timeout <= wall) expired = k + 1;
    }
    for (std::size_t k = 0; k < expired; ++k) {
      if (!due(buffer_.front(), wall)) ++counters_.released_by_wall_timeout;
      releaseFront(out);
    }
  }
  releaseDue(wall, out);
}

void StampSync::flush(std::vector<Released>* out) {
  while (!buffer_.empty()) releaseFront(out);
}

}  // namespace core
}  // namespace topo_em
