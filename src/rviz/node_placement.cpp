#include "topo_em/rviz/node_placement.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <set>
#include <sstream>

namespace topo_em {
namespace rviz_plugins {
namespace {

bool finite(const Point3& p) { return std::isfinite(p.x) && std::isfinite(p.y) && std::isfinite(p.z); }

std::string formatValue(double v) {
  if (std::isnan(v)) return "n/a";
  char text[32];
  std::snprintf(text, sizeof(text), "%.3g", v);
  return text;
}

}  // namespace

bool NodePlacement::addPose(std::uint32_t state_id, const Point3& p) {
  if (!finite(p)) return false;
  Accumulator& a = nodes_[state_id];
  ++a.count;
  // Incremental mean: no growing sums to lose precision over a long run.
  const double k = 1.0 / static_cast<double>(a.count);
  a.mean.x += (p.x - a.mean.x) * k;
  a.mean.y += (p.y - a.mean.y) * k;
  a.mean.z += (p.z - a.mean.z) * k;
  return true;
}

bool NodePlacement::centroid(std::uint32_t state_id, Point3* c) const {
  const auto it = nodes_.find(state_id);
  if (it == nodes_.end() || it->second.count == 0) return false;
  *c = it->second.mean;
  return true;
}

std::size_t NodePlacement::poseCount(std::uint32_t state_id) const {
  const auto it = nodes_.find(state_id);
  return it == nodes_.end() ? 0 : it->second.count;
}

void NodePlacement::retain(const std::vector<std::uint32_t>& live_ids) {
  const std::set<std::uint32_t> live(live_ids.begin(), live_ids.end());
  for (auto it = nodes_.begin(); it != nodes_.end();) {
    if (live.count(it->first) == 0)
      it = nodes_.erase(it);
    else
      ++it;
  }
}

std::string EdgeParams::validate() const {
  if (!(threshold >= 0.0 && threshold <= 1.0)) return "threshold must be in [0, 1]";
  if (!(node_radius >= 0.0 && std::isfinite(node_radius))) return "node_radius must be finite and >= 0";
  if (!(min_width >= 0.0 && std::isfinite(min_width))) return "min_width must be finite and >= 0";
  if (!(max_width >= min_width && std::isfinite(max_width))) return "max_width must be finite and >= min_width";
  if (!(side_offset >= 0.0 && std::isfinite(side_offset))) return "side_offset must be finite and >= 0";
  return "";
}

EdgeSet transitionEdges(const std::vector<std::uint32_t>& state_ids, const std::vector<double>& transitions,
                        const NodePlacement& placement, const EdgeParams& params) {
  EdgeSet out;
  out.error = params.validate();
  if (!out.error.empty()) return out;
  const std::size_t n = state_ids.size();
  if (transitions.size() != n * n) {
    out.error = "transitions has " + std::to_string(transitions.size()) + " values, expected " +
                std::to_string(n) + " x " + std::to_string(n);
    return out;
  }
  for (std::size_t i = 0; i < n; ++i) {
    for (std::size_t j = 0; j < n; ++j) {
      if (i == j) continue;
      const double p = transitions[i * n + j];
      if (!std::isfinite(p)) {
        ++out.non_finite;
        continue;
      }
      Point3 a, b;
      const bool placed = placement.centroid(state_ids[i], &a) && placement.centroid(state_ids[j], &b);
      if (p <= params.threshold) {
        if (placed) ++out.below_threshold;
        continue;
      }
      if (!placed) {
        ++out.unplaced;
        continue;
      }
      const double dx = b.x - a.x, dy = b.y - a.y, dz = b.z - a.z;
      const double d = std::sqrt(dx * dx + dy * dy + dz * dz);
      if (!(d > 2.0 * params.node_radius) || d <= 0.0) {
        ++out.too_close;
        continue;
      }
      const double ux = dx / d, uy = dy / d, uz = dz / d;
      // Right of the direction of travel, in the ground plane; a vertical edge has none, use +x.
      double sx = uy, sy = -ux;
      const double h = std::sqrt(sx * sx + sy * sy);
      if (h > 1e-9) {
        sx /= h;
        sy /= h;
      } else {
        sx = 1.0;
        sy = 0.0;
      }
      TransitionEdge e;
      e.from = state_ids[i];
      e.to = state_ids[j];
      e.probability = p;
      const double r = params.node_radius, o = params.side_offset;
      e.start = {a.x + ux * r + sx * o, a.y + uy * r + sy * o, a.z + uz * r};
      e.end = {b.x - ux * r + sx * o, b.y - uy * r + sy * o, b.z - uz * r};
      e.width = params.min_width + (params.max_width - params.min_width) * std::min(1.0, p);
      out.edges.push_back(e);
    }
  }
  return out;
}

std::string nodeLabel(std::uint32_t id, double stay_probability, const std::vector<std::string>& feature_names,
                      const std::vector<std::string>& feature_units, const std::vector<double>& mean,
                      std::size_t max_features) {
  std::ostringstream text;
  text << "s" << id;
  if (stay_probability >= 0.0) text << "  stay " << formatValue(stay_probability);
  const std::size_t m = std::min(feature_names.size(), mean.size());
  const std::size_t shown = std::min(m, max_features);
  for (std::size_t k = 0; k < shown; ++k) {
    text << "\n" << feature_names[k] << " = " << formatValue(mean[k]);
    const std::string unit = k < feature_units.size() ? feature_units[k] : "";
    if (!unit.empty() && unit != "1" && !std::isnan(mean[k])) text << " " << unit;
  }
  if (shown < m) text << "\n+" << (m - shown) << " more";
  return text.str();
}

}  // namespace rviz_plugins
}  // namespace topo_em
