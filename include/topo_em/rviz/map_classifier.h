// Reads history in today's map: the state of a map that best explains an observation (the
// mixture responsibilities of em.h, missing features marginalised), for the trajectory
// display's "Today's Map" colouring. No Qt, no ROS: unit-tested on its own.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "topo_em/core/em.h"

namespace topo_em {
namespace rviz_plugins {

class MapClassifier {
 public:
  // The map's M feature names, its N state ids and weights, means (N x M, row after row) and
  // covariances (N blocks of M x M row-major), as in TopoMap.msg. "" or why the map is unusable
  // (sizes disagree, not finite, a covariance not SPD); then the classifier holds no map.
  std::string setMap(const std::vector<std::string>& feature_names, const std::vector<std::uint32_t>& ids,
                     const std::vector<double>& weights, const std::vector<std::vector<double>>& means,
                     const std::vector<std::vector<double>>& covariances);
  bool hasMap() const { return !ids_.empty(); }
  void clear();

  // The id of the state with the largest responsibility for an observation given by feature
  // names and values (NaN = missing); features the map does not have are ignored. False (and
  // *id untouched) without a map or when none of the map's features is observed.
  bool classify(const std::vector<std::string>& names, const std::vector<double>& values, std::uint32_t* id) const;

 private:
  std::vector<std::string> names_;
  std::vector<std::uint32_t> ids_;
  core::Mixture mixture_;
};

}  // namespace rviz_plugins
}  // namespace topo_em
