#include "topo_em/rviz/map_classifier.h"

#include <cmath>
#include <limits>

namespace topo_em {
namespace rviz_plugins {

void MapClassifier::clear() {
  names_.clear();
  ids_.clear();
  mixture_ = core::Mixture();
}

std::string MapClassifier::setMap(const std::vector<std::string>& feature_names, const std::vector<std::uint32_t>& ids,
                                  const std::vector<double>& weights, const std::vector<std::vector<double>>& means,
                                  const std::vector<std::vector<double>>& covariances) {
  clear();
  const std::size_t n = ids.size(), m = feature_names.size();
  if (n == 0 || m == 0) return "no states or no features";
  if (weights.size() != n || means.size() != n || covariances.size() != n) return "state fields differ in size";
  core::Mixture mix;
  mix.weights.resize(static_cast<Eigen::Index>(n));
  double sum = 0.0;
  for (std::size_t j = 0; j < n; ++j) {
    if (means[j].size() != m || covariances[j].size() != m * m) return "a mean or covariance has the wrong size";
    mix.weights[static_cast<Eigen::Index>(j)] = weights[j];
    sum += weights[j];
    mix.means.push_back(Eigen::Map<const Eigen::VectorXd>(means[j].data(), static_cast<Eigen::Index>(m)));
    mix.covariances.push_back(Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(
        covariances[j].data(), static_cast<Eigen::Index>(m), static_cast<Eigen::Index>(m)));
  }
  if (std::isfinite(sum) && sum > 0.0) mix.weights /= sum;
  const std::string problem = mix.validate();
  if (!problem.empty()) return problem;
  names_ = feature_names;
  ids_ = ids;
  mixture_ = std::move(mix);
  return "";
}

bool MapClassifier::classify(const std::vector<std::string>& names, const std::vector<double>& values,
                             std::uint32_t* id) const {
  if (ids_.empty() || names.size() != values.size()) return false;
  Eigen::VectorXd o = Eigen::VectorXd::Constant(static_cast<Eigen::Index>(names_.size()),
                                                std::numeric_limits<double>::quiet_NaN());
  bool any = false;
  for (std::size_t k = 0; k < names_.size(); ++k)
    for (std::size_t q = 0; q < names.size(); ++q)
      if (names[q] == names_[k] && std::isfinite(values[q])) {
        o[static_cast<Eigen::Index>(k)] = values[q];
        any = true;
        break;
      }
  if (!any) return false;
  const Eigen::VectorXd w = core::ExpectationMaximization::responsibilities(mixture_, o);
  if (w.size() != static_cast<Eigen::Index>(ids_.size()) || !w.allFinite()) return false;
  Eigen::Index best = 0;
  w.maxCoeff(&best);
  *id = ids_[static_cast<std::size_t>(best)];
  return true;
}

}  // namespace rviz_plugins
}  // namespace topo_em
