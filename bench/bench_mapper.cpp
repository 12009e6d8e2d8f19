// Mapper re-fit cost as the store grows: an OnlineMapper (dynamic EM + transitions) fed a tour
// of 3 places (M = 4 features), re-fitted warm every 50 observations as the mapper nodelet does.
// Prints ms per warm re-fit at store sizes 1k, 5k, 20k (the default capacity, then full: the
// cost per observation stays bounded). Not a test.
#include <chrono>
#include <cstdio>
#include <random>

#include "topo_em/core/online_mapper.h"

int main() {
  using topo_em::core::OnlineMapper;
  using topo_em::core::OnlineMapperParams;
  OnlineMapperParams p;
  p.dynamic_em.feature_lower = Eigen::Vector4d(0, 0, 0, 0);
  p.dynamic_em.feature_upper = Eigen::Vector4d(1500, 5e5, 100, 2500);
  p.dynamic_em.penalty_factor = 20.0;
  OnlineMapper mapper(p, {"a", "b", "c", "d"}, {"", "", "", ""});
  const Eigen::Vector4d centre[3] = {{200, 50, 10, 2}, {300, 900, 20, 30}, {250, 80, 30, 4}};
  const Eigen::Vector4d spread(20, 15, 1.5, 1);
  std::mt19937_64 rng(1);
  std::normal_distribution<double> noise(0.0, 1.0);
  const std::size_t checkpoints[] = {1000, 5000, 20000, 30000};
  std::size_t next = 0, t = 0;
  std::printf("%-22s %12s %10s %8s\n", "observations (store)", "refit [ms]", "states", "iters");
  for (int visit = 0; next < 4; ++visit) {
    const int tour[4] = {0, 1, 2, 1};  // corridor, entrance, room, entrance, ...
    const int place = tour[visit % 4];
    for (int k = 0; k < 300 && next < 4; ++k, ++t) {
      Eigen::Vector4d o;
      for (int j = 0; j < 4; ++j) o[j] = centre[place][j] + spread[j] * noise(rng);
      mapper.addObservation(o, 0.1 * static_cast<double>(t));
      if ((t + 1) % 50 != 0) continue;
      const auto start = std::chrono::steady_clock::now();
      const auto fit = mapper.refit();
      const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
      if (t + 1 == checkpoints[next]) {
        std::printf("%8zu (%8zu)     %12.2f %10d %8d\n", t + 1, mapper.dynamicEm().storeSize(), ms, fit.num_states,
                    fit.report.em_iterations);
        ++next;
      }
    }
  }
  return 0;
}
