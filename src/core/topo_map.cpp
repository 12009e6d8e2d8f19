#include "topo_em/core/topo_map.h"

#include <algorithm>
#include <cmath>
#include <set>
#include <sstream>

#include <Eigen/Cholesky>

namespace topo_em {
namespace core {

int TopoMap::indexOf(std::uint32_t id) const {
  for (std::size_t k = 0; k < states.size(); ++k)
    if (states[k].id == id) return static_cast<int>(k);
  return -1;
}

std::string TopoMap::validate() const {
  std::ostringstream err;
  const Eigen::Index m = static_cast<Eigen::Index>(feature_names.size());
  if (!feature_units.empty() && feature_units.size() != feature_names.size())
    err << "feature_units has " << feature_units.size() << " entries, feature_names " << m << "; ";
  std::set<std::string> names;
  for (const std::string& name : feature_names)
    if (!names.insert(name).second) err << "feature '" << name << "' appears twice; ";
  std::set<std::uint32_t> ids;
  double weight_sum = 0.0;
  for (const MapState& s : states) {
    if (!ids.insert(s.id).second) err << "state id " << s.id << " appears twice; ";
    if (s.mean.size() != m) err << "state " << s.id << ": mean has " << s.mean.size() << " values, expected " << m << "; ";
    else if (!s.mean.allFinite()) err << "state " << s.id << ": mean not finite; ";
    if (s.covariance.rows() != m || s.covariance.cols() != m)
      err << "state " << s.id << ": covariance is " << s.covariance.rows() << "x" << s.covariance.cols() << ", expected " << m << "x" << m << "; ";
    else if (!s.covariance.allFinite() || Eigen::LLT<Eigen::MatrixXd>(s.covariance).info() != Eigen::Success)
      err << "state " << s.id << ": covariance not symmetric positive definite; ";
    if (!(s.weight >= 0.0 && s.weight <= 1.0)) err << "state " << s.id << ": weight " << s.weight << " outside [0,1]; ";
    weight_sum += s.weight;
  }
  if (!states.empty() && std::abs(weight_sum - 1.0) > 1e-6) err << "weights sum to " << weight_sum << ", not 1; ";
  // The structure covariance_type names. The tolerance admits a hand-edited or foreign file
  // rounded to fewer digits (as map_file's symmetry check); EM writes exact zeros and copies.
  // The names are em.h's toString(CovarianceType), spelled out: topo_map.cpp does not depend on
  // the EM (the fuzz targets build it without em.cpp).
  if (covariance_type != "full" && covariance_type != "diagonal" && covariance_type != "tied" &&
      covariance_type != "tied_diagonal") {
    err << "covariance_type is \"" << covariance_type << "\", expected \"full\", \"diagonal\", \"tied\" or \"tied_diagonal\"; ";
  } else if (covariance_type != "full") {
    const bool diagonal = covariance_type == "diagonal" || covariance_type == "tied_diagonal";
    const bool tied = covariance_type == "tied" || covariance_type == "tied_diagonal";
    constexpr double kStructureTolerance = 1e-9;
    for (const MapState& s : states) {
      if (s.covariance.rows() != m || s.covariance.cols() != m || !s.covariance.allFinite() || m == 0) continue;
      const double scale = std::max(1e-300, s.covariance.cwiseAbs().maxCoeff());
      Eigen::MatrixXd off = s.covariance;
      off.diagonal().setZero();
      if (diagonal && off.cwiseAbs().maxCoeff() > kStructureTolerance * scale)
        err << "state " << s.id << ": covariance_type " << covariance_type << " but the covariance is not diagonal; ";
      const MapState& first = states.front();
      if (tied && first.covariance.rows() == m && first.covariance.cols() == m && first.covariance.allFinite() &&
          (s.covariance - first.covariance).cwiseAbs().maxCoeff() > kStructureTolerance * scale)
        err << "state " << s.id << ": covariance_type " << covariance_type << " but its covariance differs from state "
            << first.id << "'s; ";
    }
  }
  const Eigen::Index n = static_cast<Eigen::Index>(states.size());
  if (transitions.size() != 0) {
    if (transitions.rows() != n || transitions.cols() != n)
      err << "transitions are " << transitions.rows() << "x" << transitions.cols() << ", expected " << n << "x" << n << "; ";
    else if (!transitions.allFinite() || (transitions.array() < 0.0).any())
      err << "transitions not finite and non-negative; ";
    else
      for (Eigen::Index i = 0; i < n; ++i)
        if (std::abs(transitions.row(i).sum() - 1.0) > 1e-6) err << "transition row " << i << " sums to " << transitions.row(i).sum() << "; ";
  }
  if (transition_counts.size() != 0) {
    if (transition_counts.rows() != n || transition_counts.cols() != n)
      err << "transition_counts are " << transition_counts.rows() << "x" << transition_counts.cols() << ", expected "
          << n << "x" << n << "; ";
    else if (!transition_counts.allFinite() || (transition_counts.array() < 0.0).any())
      err << "transition_counts not finite and non-negative; ";
  }
  for (const LineageEntry& e : lineage) {
    if (ids.count(e.new_id) == 0) err << "lineage names state " << e.new_id << ", which is not in the map; ";
    if (!(e.fraction > 0.0 && e.fraction <= 1.0)) err << "lineage fraction " << e.fraction << " outside (0, 1]; ";
  }
  std::string s = err.str();
  if (s.size() >= 2) s.resize(s.size() - 2);
  return s;
}

}  // namespace core
}  // namespace topo_em
