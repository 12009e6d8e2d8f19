#include "topo_em/core/graph_edges.h"

#include <cmath>
#include <sstream>

namespace topo_em {
namespace core {

std::string GraphEdgeParams::validate() const {
  std::ostringstream err;
  if (!(min_share > 0.0 && min_share <= 1.0)) err << "min_share must be in (0, 1]; ";
  if (!(min_count >= 0.0 && std::isfinite(min_count))) err << "min_count must be finite and >= 0; ";
  std::string s = err.str();
  if (s.size() >= 2) s.resize(s.size() - 2);
  return s;
}

std::vector<GraphEdge> graphEdges(const Eigen::MatrixXd& counts, const GraphEdgeParams& params) {
  std::vector<GraphEdge> edges;
  const Eigen::Index n = counts.rows();
  if (!params.validate().empty() || counts.cols() != n || !counts.allFinite() || (counts.array() < 0.0).any())
    return edges;
  for (Eigen::Index i = 0; i < n; ++i) {
    double departures = 0.0;  // summed directly: row sum - stay would lose digits to the stay
    for (Eigen::Index j = 0; j < n; ++j)
      if (j != i) departures += counts(i, j);
    if (!(departures > 0.0)) continue;
    for (Eigen::Index j = 0; j < n; ++j) {
      if (j == i) continue;
      const double c = counts(i, j);
      const double share = c / departures;
      if (c >= params.min_count && share >= params.min_share)
        edges.push_back({static_cast<int>(i), static_cast<int>(j), c, share});
    }
  }
  return edges;
}

}  // namespace core
}  // namespace topo_em
