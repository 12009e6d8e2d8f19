#include "topo_em/rviz/node_placement.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <sstream>

namespace topo_em {
namespace rviz_plugins {
namespace {

constexpr double kPi = 3.14159265358979323846;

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

std::vector<NodeSpot> placeNodes(const std::vector<std::uint32_t>& ids, const std::vector<double>& strength,
                                 const NodePlacement& placement, double spacing) {
  const std::size_t n = ids.size();
  const bool have_strength = strength.size() == n * n;
  std::vector<NodeSpot> spots(n);
  std::vector<bool> placed(n, false);
  std::map<std::uint32_t, int> children;  // anchor id -> states put beside it so far
  std::size_t first_placed = n;
  for (std::size_t i = 0; i < n; ++i) {
    spots[i].id = spots[i].anchor = ids[i];
    if (placement.centroid(ids[i], &spots[i].position)) {
      spots[i].has_poses = placed[i] = true;
      if (first_placed == n) first_placed = i;
    }
  }
  auto besides = [&](std::size_t i, std::size_t j) {
    const int k = children[ids[j]]++;
    const double a = kPi / 2.0 + k * kPi / 3.0;
    spots[i].position = {spots[j].position.x + spacing * std::cos(a), spots[j].position.y + spacing * std::sin(a),
                         spots[j].position.z};
    spots[i].anchor = ids[j];
    placed[i] = true;
  };
  auto link = [&](std::size_t i, std::size_t j) {
    if (!have_strength) return 0.0;
    const double s = strength[i * n + j] + strength[j * n + i];
    return std::isfinite(s) ? s : 0.0;
  };
  // Strongest links first, one state per pass, so a chain hangs off its placed end.
  for (bool progress = true; progress;) {
    progress = false;
    double best = 0.0;
    std::size_t bi = n, bj = n;
    for (std::size_t i = 0; i < n; ++i) {
      if (placed[i]) continue;
      for (std::size_t j = 0; j < n; ++j) {
        if (!placed[j] || j == i) continue;
        const double s = link(i, j);
        if (s > best) {
          best = s;
          bi = i;
          bj = j;
        }
      }
    }
    if (bi < n) {
      besides(bi, bj);
      progress = true;
    }
  }
  for (std::size_t i = 0, ring = 0; i < n; ++i) {
    if (placed[i]) continue;
    if (first_placed < n) {
      besides(i, first_placed);
    } else {
      const double a = 2.0 * kPi * static_cast<double>(ring++) / static_cast<double>(n);
      spots[i].position = {spacing * std::cos(a), spacing * std::sin(a), 0.0};
    }
  }
  return spots;
}

std::string EdgeParams::validate() const {
  if (!(node_radius >= 0.0 && std::isfinite(node_radius))) return "node_radius must be finite and >= 0";
  if (!(min_width >= 0.0 && std::isfinite(min_width))) return "min_width must be finite and >= 0";
  if (!(max_width >= min_width && std::isfinite(max_width))) return "max_width must be finite and >= min_width";
  if (!(side_offset >= 0.0 && std::isfinite(side_offset))) return "side_offset must be finite and >= 0";
  return "";
}

EdgeSet transitionEdges(const std::vector<NodeSpot>& spots, const std::vector<GraphLink>& links,
                        const EdgeParams& params) {
  EdgeSet out;
  out.error = params.validate();
  if (!out.error.empty()) return out;
  for (const GraphLink& l : links) {
    if (l.from >= spots.size() || l.to >= spots.size() || l.from == l.to || !std::isfinite(l.share)) {
      ++out.bad_links;
      continue;
    }
    const Point3 a = spots[l.from].position, b = spots[l.to].position;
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
    e.from = spots[l.from].id;
    e.to = spots[l.to].id;
    e.share = l.share;
    const double r = params.node_radius, o = params.side_offset;
    e.start = {a.x + ux * r + sx * o, a.y + uy * r + sy * o, a.z + uz * r};
    e.end = {b.x - ux * r + sx * o, b.y - uy * r + sy * o, b.z - uz * r};
    e.width = params.min_width + (params.max_width - params.min_width) * std::min(1.0, std::max(0.0, l.share));
    out.edges.push_back(e);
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
  if (shown < m && max_features > 0) text << "\n+" << (m - shown) << " more";
  return text.str();
}

}  // namespace rviz_plugins
}  // namespace topo_em
