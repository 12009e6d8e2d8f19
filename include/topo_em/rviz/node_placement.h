// Where the topological map display draws things. The map has no metric information (paper,
// section 2), so a state's node is put at the centroid of the robot's positions at the times the
// state was the most likely one; the graph's edges (core::graphEdges) become arrows between them.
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
  // Forgets every pose (the display rebuilds the centroids from its samples at each new map,
  // by the ids the lineage maps them to).
  void clear() { nodes_.clear(); }
  std::size_t placedCount() const { return nodes_.size(); }

 private:
  struct Accumulator {
    Point3 mean;  // [m]
    std::size_t count = 0;
  };
  std::map<std::uint32_t, Accumulator> nodes_;
};

// Where each state of a map is drawn: at its centroid when it has poses, otherwise (no State
// has named it yet: it was added at the newest re-fit, or the robot has not been there since)
// beside its strongest neighbour, and marked as such.
struct NodeSpot {
  std::uint32_t id = 0;
  Point3 position;          // [m]
  bool has_poses = false;   // false: "no pose yet", placed beside `anchor`
  std::uint32_t anchor = 0; // the state it sits beside (itself when has_poses)
};

// One spot per id, in ids' order. `strength` is N x N row-major over ids (the map's soft
// transition counts, or its transition probabilities; may be empty): a state without poses
// sits `spacing` [m] beside the placed state j with the largest strength(i, j) + strength(j, i)
// > 0, placed in turn (a chain of unplaced states hangs off its placed end); with no such
// neighbour beside the first placed state; with no placed state at all, on a circle of radius
// `spacing` around the origin. The k-th state beside one anchor goes at the angle 90 + 60 k
// degrees in the ground plane, so they do not pile up.
std::vector<NodeSpot> placeNodes(const std::vector<std::uint32_t>& ids, const std::vector<double>& strength,
                                 const NodePlacement& placement, double spacing);

// One edge of the map's graph, i -> j, by index into the spots (core::graphEdges' output).
struct GraphLink {
  std::size_t from = 0;
  std::size_t to = 0;
  double share = 0.0;  // share of i's departures [1]
};

struct EdgeParams {
  double node_radius = 0.2;    // arrows start and end this far from the nodes [m]
  double min_width = 0.01;     // arrow width at share 0 [m]
  double max_width = 0.1;      // arrow width at share 1 [m]
  double side_offset = 0.05;   // each arrow is shifted this far to its right, so i->j and j->i do not overlap [m]

  // "" when usable, otherwise what is wrong.
  std::string validate() const;
};

// One arrow i -> j, i != j.
struct TransitionEdge {
  std::uint32_t from = 0;
  std::uint32_t to = 0;
  double share = 0.0;        // share of from's departures [1]
  Point3 start;              // [m]
  Point3 end;                // tip of the arrow [m]
  double width = 0.0;        // min_width + (max_width - min_width) * share [m]
};

struct EdgeSet {
  std::vector<TransitionEdge> edges;
  std::size_t too_close = 0;        // both ends closer than 2 node radii: no room for an arrow
  std::size_t bad_links = 0;        // an index outside the spots, a self link or a non-finite share: skipped
  std::string error;                // "" unless the params are unusable (then edges is empty)
};

// The arrows of the graph's edges between the spots. Self transitions are not arrows (they
// are a state's persistence).
EdgeSet transitionEdges(const std::vector<NodeSpot>& spots, const std::vector<GraphLink>& links,
                        const EdgeParams& params);

// The text shown under a node: "s<id>  stay <A_jj>" then one line "name = value unit" per
// feature mean, at most `max_features` of them (a line "+k more" tells how many were left out;
// none with max_features 0: the label is the id and the stay alone).
// Means that are NaN print as "n/a". A `stay_probability` < 0 or NaN leaves the "stay" part out.
std::string nodeLabel(std::uint32_t id, double stay_probability, const std::vector<std::string>& feature_names,
                      const std::vector<std::string>& feature_units, const std::vector<double>& mean,
                      std::size_t max_features);

}  // namespace rviz_plugins
}  // namespace topo_em
