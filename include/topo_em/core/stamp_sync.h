// Puts the readings of several sensors into stamp order before they reach the FeatureExtractor,
// so an observation depends on the readings' stamps only, never on the order in which their
// messages arrived (two topics are two connections: a sonar message stamped just before a scan
// may arrive just after it). Eigen + STL only.
//
// A reading waits in a buffer until nothing that sorts before it can still arrive in time:
//   - every other sensor has delivered a reading stamped at or after it (each sensor's own
//     messages come in order: one publisher, one connection), or
//   - the stamp clock (the newest stamp delivered by any sensor) has passed its stamp by
//     `slop` and it has waited `slop` of wall time: data more than `slop` behind the others in
//     stamp time and in wall time is late (the wall part absorbs bursts: a process that stalls
//     reads one connection's backlog before another's, stamps far apart, microseconds apart), or
//   - it has waited `wall_timeout` of wall time (every sensor stopped: the bag ended or was
//     paused; 0 = no wall bound, as in the offline tool).
// The wait is in stamp time, not ROS time: with use_sim_time and rosbag play -r 2 it is slop of
// bag time, and it does not depend on how ROS time relates to the sensors' clocks. A silent
// sensor does not hold the others back: the stamp clock moves on with them, and the extractor's
// timeout makes the silent sensor's features missing.
//
// Release order: by stamp; at equal stamps the other sensors by index, the publishing sensor's
// reading last, then in arrival order. So the observation at a scan stamped t holds every
// reading stamped up to t. The offline tool runs its bag through the same buffer (in the bag's
// order, with no wall bound): rosbag's own order at equal stamps is arbitrary (its view's heap
// alternates the simulator's scan and sonar of one stamp), the buffer's is not, and live and
// offline observations are the same.
#pragma once

#include <cstddef>
#include <deque>
#include <string>
#include <vector>

#include "topo_em/core/free_area.h"

namespace topo_em {
namespace core {

class StampSync {
 public:
  struct Params {
    double slop = 0.05;          ///< stamp time a reading waits for older readings of the others [s]; 0 = none
    double wall_timeout = 0.5;   ///< wall time a reading waits at most [s]; 0 = unbounded (offline)
    double time_reset_threshold = 0.5;  ///< a sensor's stamp back by more than this: new timeline [s]
    std::string validate() const;  ///< "" or what is wrong
  };

  /// One reading handed on, in release order.
  struct Released {
    std::size_t sensor = 0;
    double stamp = 0.0;  ///< [s]
    FreeAreaReading reading;
    long long tag = 0;  ///< the caller's, from add() (the nodelet: the stamp in ns, exactly)
    /// Arrived after a reading that sorts after it had been released: it could not be put in
    /// order (more than `slop` of stamp time late, or after a wall timeout). The caller uses it
    /// for later observations only, never for one of its own stamp.
    bool late = false;
  };

  struct Counters {
    std::vector<std::size_t> late;          ///< per sensor: readings released late
    std::size_t released_by_wall_timeout = 0;  ///< readings released because their wall wait ran out
    std::size_t time_resets = 0;            ///< new timelines (buffer flushed)
  };

  /// publish_sensor: the sensor whose readings make observations (sorted last at equal stamps).
  StampSync(const Params& params, std::size_t num_sensors, std::size_t publish_sensor);
  StampSync() : StampSync(Params(), 1, 0) {}

  /// A reading of `sensor` (< num_sensors) stamped `stamp` [s], arriving at `wall` [s, any
  /// monotonic clock: the nodelet's steady clock, the offline tool's bag record time]; appends
  /// the readings now due to *out. Non-finite stamps pass at once.
  void add(std::size_t sensor, double stamp, double wall, const FreeAreaReading& reading, std::vector<Released>* out,
           long long tag = 0);
  /// Releases what is due at `wall`: waited the slop, or wall_timeout (with all before it).
  void poll(double wall, std::vector<Released>* out);
  /// Releases everything (end of input).
  void flush(std::vector<Released>* out);

  std::size_t pending() const { return buffer_.size(); }
  const Counters& counters() const { return counters_; }
  const Params& params() const { return params_; }

 private:
  struct Entry {
    double stamp;
    std::size_t rank;  ///< the sensor index; the publish sensor's: num_sensors (last)
    std::size_t sensor;
    double wall;
    FreeAreaReading reading;
    long long tag;
  };
  bool before(double stamp_a, std::size_t rank_a, double stamp_b, std::size_t rank_b) const {
    return stamp_a < stamp_b || (stamp_a == stamp_b && rank_a < rank_b);
  }
  bool due(const Entry& e, double wall) const;
  void releaseFront(std::vector<Released>* out);
  void releaseDue(double wall, std::vector<Released>* out);
  void clearTimeline();

  Params params_;
  std::size_t num_sensors_;
  std::size_t publish_sensor_;
  std::deque<Entry> buffer_;        ///< sorted by (stamp, rank), stable
  std::vector<double> newest_;      ///< per sensor: newest stamp delivered [s], -inf = none
  double clock_;                    ///< newest stamp delivered by any sensor [s]
  bool have_released_ = false;
  double released_stamp_ = 0.0;     ///< the last released reading's key
  std::size_t released_rank_ = 0;
  Counters counters_;
};

}  // namespace core
}  // namespace topo_em
