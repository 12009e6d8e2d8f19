// Cost of feature extraction per reading: laser free area (+ window update), sonar ring union
// (+ window update), and one observation. Not a test: prints a table.
//   bench_features [repetitions=5]
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <random>
#include <vector>

#include "topo_em/core/features.h"
#include "topo_em/core/free_area.h"

namespace {

using topo_em::core::AddStatus;
using topo_em::core::FeatureExtractor;
using topo_em::core::LaserFreeAreaCalculator;
using topo_em::core::LaserScanView;
using topo_em::core::SensorKind;
using topo_em::core::SonarFreeAreaCalculator;
using topo_em::core::SonarTransducer;

constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = kPi / 180.0;

// Median over repetitions of the mean time per call [us].
template <typename F>
double microsecondsPerCall(int repetitions, int calls, F&& f) {
  std::vector<double> per_call;
  for (int r = 0; r < repetitions; ++r) {
    const auto t0 = std::chrono::steady_clock::now();
    for (int i = 0; i < calls; ++i) f(i);
    const auto t1 = std::chrono::steady_clock::now();
    per_call.push_back(std::chrono::duration<double, std::micro>(t1 - t0).count() / calls);
  }
  std::sort(per_call.begin(), per_call.end());
  return per_call[per_call.size() / 2];
}

// Ranges of a 180-degree, 361-beam scan in an 8 m x 5 m room, with noise and a few NaN.
std::vector<std::vector<float>> laserScans(int count, std::mt19937_64* rng) {
  std::normal_distribution<double> noise(0.0, 0.01);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::vector<std::vector<float>> scans(count, std::vector<float>(361));
  for (auto& s : scans) {
    const double px = 1.0 + 6.0 * u(*rng), py = 1.0 + 3.0 * u(*rng), yaw = 2.0 * kPi * u(*rng);
    for (int i = 0; i < 361; ++i) {
      const double t = yaw - 0.5 * kPi + 0.5 * kDeg * i, dx = std::cos(t), dy = std::sin(t);
      double d = 1e9;
      if (dx > 1e-12) d = std::min(d, (8.0 - px) / dx);
      if (dx < -1e-12) d = std::min(d, -px / dx);
      if (dy > 1e-12) d = std::min(d, (5.0 - py) / dy);
      if (dy < -1e-12) d = std::min(d, -py / dy);
      s[i] = u(*rng) < 0.01 ? std::nanf("") : static_cast<float>(d + noise(*rng));
    }
  }
  return scans;
}

std::vector<SonarTransducer> ring(int n, double radius, double aperture) {
  std::vector<SonarTransducer> r;
  for (int k = 0; k < n; ++k) {
    SonarTransducer t;
    t.yaw = 2.0 * kPi * k / n;
    t.x = radius * std::cos(t.yaw);
    t.y = radius * std::sin(t.yaw);
    t.aperture = aperture;
    t.min_range = 0.1;
    t.max_range = 5.0;
    r.push_back(t);
  }
  return r;
}

}  // namespace

int main(int argc, char** argv) {
  const int repetitions = argc > 1 ? std::max(1, std::atoi(argv[1])) : 5;
  std::mt19937_64 rng(7);
  const int kScans = 2000, kCalls = 20000;
  const std::vector<std::vector<float>> scans = laserScans(kScans, &rng);

  FeatureExtractor::Params fp;
  fp.sensors = {{"laser", SensorKind::kLaser, 1.0, 30.0, topo_em::core::laserMaxFreeArea(kPi, 30.0)},
                {"sonar", SensorKind::kSonar, 1.0, 5.0, kPi * 5.3 * 5.3}};
  FeatureExtractor fx(fp);
  if (!fx.ok()) {
    std::fprintf(stderr, "bad params: %s\n", fx.error().c_str());
    return 1;
  }
  const LaserFreeAreaCalculator laser;
  double sink = 0.0;
  double stamp = 0.0;

  LaserScanView v;
  v.angle_min = -0.5 * kPi;
  v.angle_increment = 0.5 * kDeg;
  v.range_min = 0.05;
  v.range_max = 30.0;
  v.size = 361;
  const double us_laser = microsecondsPerCall(repetitions, kCalls, [&](int i) {
    v.ranges = scans[i % kScans].data();
    sink += laser.compute(v).area;
  });
  const double us_laser_window = microsecondsPerCall(repetitions, kCalls, [&](int i) {
    v.ranges = scans[i % kScans].data();
    stamp += 0.025;  // 40 Hz: 80 readings in the 2 s window
    if (fx.addLaser("laser", stamp, laser.compute(v)) != AddStatus::kAdded) sink += 1.0;
  });

  std::printf("%-44s %10s\n", "operation", "us/call");
  std::printf("%-44s %10.2f\n", "laser free area, 361 beams", us_laser);
  std::printf("%-44s %10.2f\n", "laser free area + window update, 361 beams", us_laser_window);

  std::uniform_real_distribution<double> echo(0.2, 6.0);  // some beyond 5 m: no echo
  for (const auto& cfg : {std::make_pair(16, 15.0), std::make_pair(16, 30.0), std::make_pair(24, 15.0),
                          std::make_pair(24, 30.0)}) {
    SonarFreeAreaCalculator::Params sp;
    sp.transducers = ring(cfg.first, 0.25, cfg.second * kDeg);
    const SonarFreeAreaCalculator sonar(sp);
    std::vector<std::vector<double>> readings(kScans, std::vector<double>(cfg.first));
    for (auto& r : readings) {
      for (double& x : r) x = echo(rng);
    }
    const double us_sonar = microsecondsPerCall(repetitions, kCalls / 4, [&](int i) {
      stamp += 0.025;
      if (fx.addSonar("sonar", stamp, sonar.compute(readings[i % kScans])) != AddStatus::kAdded) sink += 1.0;
    });
    char label[96];
    std::snprintf(label, sizeof(label), "sonar union + window update, %d x %.0f deg", cfg.first, cfg.second);
    std::printf("%-44s %10.2f\n", label, us_sonar);
  }

  // Fill both windows (2 s at 40 Hz) so that observe() computes every feature.
  SonarFreeAreaCalculator::Params sp;
  sp.transducers = ring(16, 0.25, 30.0 * kDeg);
  const SonarFreeAreaCalculator sonar16(sp);
  const std::vector<double> echoes(16, 2.0);
  for (int i = 0; i < 80; ++i) {
    stamp += 0.025;
    v.ranges = scans[i].data();
    fx.addLaser("laser", stamp, laser.compute(v));
    fx.addSonar("sonar", stamp, sonar16.compute(echoes));
  }
  if (fx.observe(stamp).allMissing()) std::fprintf(stderr, "observation unexpectedly missing\n");
  const double us_observe = microsecondsPerCall(repetitions, kCalls, [&](int) { sink += fx.observe(stamp).values.sum(); });
  std::printf("%-44s %10.2f\n", "observe (4 features, 80-sample windows)", us_observe);
  std::fprintf(stderr, "(checksum %g)\n", sink);
  return 0;
}
