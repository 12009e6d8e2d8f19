// A seeded stream of observations of known places, shared by the dynamic EM tests and the state
// matching tests: two features in very different units (free area [m^2] in 0..100 and its
// variance [m^4] in 0..1000), Gaussian within a place; the robot dwells 50 observations in a
// place, then moves on. Header-only, ROS-free.
#pragma once

#include <cstddef>
#include <cstdint>
#include <random>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include "topo_em/core/dynamic_em.h"

namespace topo_em {
namespace test {

struct Places {
  std::vector<Eigen::Vector2d> mu{{10, 100}, {50, 600}, {80, 200}, {30, 900}};  ///< place means
  Eigen::Vector2d sd{2.0, 30.0};                                                ///< within-place std
  std::mt19937_64 rng;
  std::normal_distribution<double> g;
  explicit Places(std::uint64_t seed) : rng(seed) {}
  Eigen::VectorXd draw(int place) {
    return Eigen::Vector2d(mu[static_cast<std::size_t>(place)][0] + sd[0] * g(rng),
                           mu[static_cast<std::size_t>(place)][1] + sd[1] * g(rng));
  }
};

/// The dynamic EM's parameters for that feature space (its bounds).
inline core::DynamicEmParams params2d() {
  core::DynamicEmParams p;
  p.feature_lower = Eigen::Vector2d(0, 0);
  p.feature_upper = Eigen::Vector2d(100, 1000);
  return p;
}

/// Index of the map state nearest (in sd units) to a place mean, and that distance.
inline std::pair<int, double> nearest(const core::TopoMap& m, const Eigen::Vector2d& mu, const Eigen::Vector2d& sd) {
  int best = -1;
  double bd = 1e300;
  for (int j = 0; j < m.numStates(); ++j) {
    const double d = (m.states[static_cast<std::size_t>(j)].mean - mu).cwiseQuotient(sd).norm();
    if (d < bd) {
      bd = d;
      best = j;
    }
  }
  return {best, bd};
}

}  // namespace test
}  // namespace topo_em
