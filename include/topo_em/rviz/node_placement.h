// Where the topological map display draws things. The map has no metric information (paper,
// section 2), so a state's node is put at the centroid of the robot's positions at the times the
// state was the most likely one; transitions become arrows between those centroids.
// No Qt, no ROS: unit-tested on its own.
#pragma once

#include <cstddef>
#include <cstdint>
#include <map>
#include <string>
#include <vector>

namespace topo_em {
namespace rviz_plugins {

// A position in the display's fixed frame [m].
struct Point3 {
  double x = 0.0;
  double y = 0.0;
  double z = 0.0;
};

// Running centroid of the positions seen per state id.
class NodePlacement {
 public:
  // Adds the robot's position `p` [m] at a time the most likely state was `state_id`.
  // A non-finite position is refused (returns false) and leaves the centroid unchanged.
  bool addPose(std::uint32_t state_id, const Point3& p);
  // The centroid [m] of the positions added for `state_id`; false if there were none.
  bool centroid(std::uint32_t state_id, Point3* c) const;
  std::size_t poseCount(std::uint32_t state_id) const;
  // Forgets the states not in `live_ids` (removed from the map: their ids are never reused).
  void retain(const std::vector<std::uint32_t>& live_ids);
  void clear() { nodes_.clear(); }
  std::size_t placedCount() const { return nodes_.size(); }

 private:
  struct Accumulator {
    Point3 mean;  // [m]
    std::size_t count = 0;
  };
  std::map<std::uint32_t, Accumulator> nodes_;
};

struct EdgeParams {
  double threshold = 0.05;     // transitions with probability <= threshold are not drawn [1]
  double node_radius = 0.2;    // arrows start and end this far from the centroids [m]
  double min_width = 0.01;     // arrow width at probability 0 [m]
  double max_width = 0.1;      // arrow width at probability 1 [m]
  double side_offset = 0.05;   // each arrow is shifted this far to its right, so i->j and j->i do not overlap [m]

  // "" when usable, otherwise what is wrong.
  std::string validate() const;
};

// One transition arrow i -> j, i != j, between two placed states.
struct TransitionEdge {
  std::uint32_t from = 0;
  std::uint32_t to = 0;
  double probability = 0.0;  // A[i][j] [1]
  Point3 start;              // [m]
  Point3 end;                // tip of the arrow [m]
  double width = 0.0;        // min_width + (max_width - min_width) * probability [m]
};

struct EdgeSet {
  std::vector<TransitionEdge> edges;
  std::size_t below_threshold = 0;  // transitions i != j between placed states, not drawn
  std::size_t unplaced = 0;         // transitions above threshold with an end not placed yet
  std::size_t too_close = 0;        // both ends closer than 2 node radii: no room for an arrow
  std::size_t non_finite = 0;       // NaN/Inf probabilities (bad input), skipped
  std::string error;                // "" unless the input is unusable (then edges is empty)
};

// The arrows for the transition matrix `transitions` (N x N row-major over `state_ids`, as in
// TopoMap.msg). Self transitions are not arrows (they are a state's persistence).
EdgeSet transitionEdges(const std::vector<std::uint32_t>& state_ids, const std::vector<double>& transitions,
                        const NodePlacement& placement, const EdgeParams& params);

// The text shown under a node: "s<id>  stay <A_jj>" then one line "name = value unit" per
// feature mean, at most `max_features` of them (a line "+k more" tells how many were left out).
// Means that are NaN print as "n/a". A `stay_probability` < 0 or NaN leaves the "stay" part out.
std::string nodeLabel(std::uint32_t id, double stay_probability, const std::vector<std::string>& feature_names,
                      const std::vector<std::string>& feature_units, const std::vector<double>& mean,
                      std::size_t max_features);

}  // namespace rviz_plugins
}  // namespace topo_em
