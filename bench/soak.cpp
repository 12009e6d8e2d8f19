// Soak of the online mapper and localizer (issue 7a): a long seeded stream of the paper's four
// features through core::FeatureExtractor -> core::OnlineMapper (re-fit on core::RefitSchedule
// with mapper.yaml's refit_* parameters, as the mapper nodelet's worker does) -> core::HmmFilter (every
// observation; setMap after each fitted refit, as the localizer nodelet does on each TopoMap),
// with the shipped parameters of launch/config/{features,mapper,localizer}.yaml.
// Every block of observations it samples VmRSS/VmHWM from /proc/self/status and the wall and
// CPU time the block took (its refits included), and prints a table, an optional CSV and a
// summary: is resident memory bounded, is the cost per observation flat once the store is full.
// Not a test: no pass/fail, it prints what it measured.
//
// The stream (why it looks like the pipeline's): per-reading free areas are generated, not
// features, so the features are the real 2 s window mean and variance of core::FeatureExtractor
// with its min_count, timeouts and missing values. 3-5 places (seeded), each with a laser and a
// sonar free-area level; the robot dwells 10-60 s in a place, then crosses to a neighbour in 2 s
// (areas blend linearly: the windows that straddle the doorway are the paper's "transition"
// observations). Within a place the area drifts (AR(1), correlation time 8 s, the robot moving
// along a corridor), has white reading noise, and people occlude part of the laser view in
// ~1 s bursts. Rates as the simulator's demo bag: laser 40 Hz (one observation per scan,
// publish_on: laser), sonar ring 10 Hz. The sonar falls silent for 3 s about every 10 min
// (its features go missing after the 1 s timeout), and the robot is switched off for 30 s
// about every hour (a stamp gap > max_gap: a transition break, windows start again). The
// features' scale follows a simulator bag (paper world, 40 Hz): laser area 10-45 m^2 with
// window variances mostly < 1 m^4, sonar 10-35 m^2.
//
// Usage: soak [--observations N] [--block N] [--print-every N] [--seed S] [--places K]
//             [--config DIR] [--csv FILE] [--max-minutes M] [--store-capacity N] [--refit-period N]
#include <time.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "topo_em/core/features.h"
#include "topo_em/core/hmm.h"
#include "topo_em/core/online_mapper.h"
#include "topo_em/tools/offline_pipeline.h"

namespace {

using topo_em::core::FeatureExtractor;
using topo_em::core::FreeAreaReading;
using topo_em::core::HmmFilter;
using topo_em::core::OnlineMapper;

struct Options {
  std::size_t observations = 1000000;
  std::size_t block = 10000;
  std::size_t print_every = 100000;
  std::uint64_t seed = 1;
  int places = 0;  // 0: 3..5 from the seed
  std::string config_dir;
  std::string csv;
  double max_minutes = 25.0;  // 0 = no limit
  // What-if overrides of mapper.yaml (0 = the file's value); the banner says when one is used.
  std::size_t store_capacity = 0;
  int refit_period = 0;
};

void usage(const char* argv0) {
  std::fprintf(stderr,
               "usage: %s [--observations N (1000000)] [--block N (10000)] [--print-every N (100000)]\n"
               "          [--seed S (1)] [--places K (0 = 3..5 from the seed)] [--config DIR (launch/config)]\n"
               "          [--csv FILE] [--max-minutes M (25; 0 = no limit: stops early, saying so)]\n"
               "          [--store-capacity N] [--refit-period N] (what-if overrides of mapper.yaml)\n",
               argv0);
}

bool parseArgs(int argc, char** argv, Options* o) {
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (i + 1 >= argc) return false;
    const char* v = argv[++i];
    char* end = nullptr;
    if (a == "--observations") o->observations = std::strtoull(v, &end, 10);
    else if (a == "--block") o->block = std::strtoull(v, &end, 10);
    else if (a == "--print-every") o->print_every = std::strtoull(v, &end, 10);
    else if (a == "--seed") o->seed = std::strtoull(v, &end, 10);
    else if (a == "--places") o->places = static_cast<int>(std::strtol(v, &end, 10));
    else if (a == "--max-minutes") o->max_minutes = std::strtod(v, &end);
    else if (a == "--store-capacity") o->store_capacity = std::strtoull(v, &end, 10);
    else if (a == "--refit-period") o->refit_period = static_cast<int>(std::strtol(v, &end, 10));
    else if (a == "--config") { o->config_dir = v; continue; }
    else if (a == "--csv") { o->csv = v; continue; }
    else return false;
    if (end == v || *end != '\0') return false;
  }
  return o->observations > 0 && o->block > 0 && o->print_every > 0 && o->places >= 0 && o->places <= 16 &&
         o->max_minutes >= 0.0 && o->refit_period >= 0;
}

// VmRSS and VmHWM of this process [KiB], from /proc/self/status.
void residentKiB(long* rss, long* hwm) {
  *rss = *hwm = -1;
  std::ifstream in("/proc/self/status");
  std::string line;
  while (std::getline(in, line)) {
    if (line.compare(0, 6, "VmRSS:") == 0) *rss = std::strtol(line.c_str() + 6, nullptr, 10);
    if (line.compare(0, 6, "VmHWM:") == 0) *hwm = std::strtol(line.c_str() + 6, nullptr, 10);
  }
}

double cpuSeconds() {
  timespec ts{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

double wallSeconds() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

// The synthetic robot (see the file comment). All randomness from one seeded engine.
class Stream {
 public:
  static constexpr double kLaserRate = 40.0;  // [Hz], one observation per scan
  static constexpr double kSonarRate = 10.0;  // [Hz]

  Stream(std::uint64_t seed, int places) : rng_(seed) {
    std::uniform_int_distribution<int> count(3, 5);
    const int n = places > 0 ? places : count(rng_);
    // Levels drawn until every pair of places differs by >= 2.5 drift std in laser or sonar
    // area (places the sensors cannot tell apart are one place for the map anyway).
    std::uniform_real_distribution<double> laser(12.0, 45.0), sonar(10.0, 35.0);
    std::uniform_real_distribution<double> laser_sd(3.0, 8.0), sonar_sd(1.0, 4.0);
    while (static_cast<int>(places_.size()) < n) {
      Place p{laser(rng_), sonar(rng_), laser_sd(rng_), sonar_sd(rng_)};
      bool distinct = true;
      for (const Place& q : places_)
        distinct = distinct && (std::abs(p.laser - q.laser) >= 2.5 * std::max(p.laser_sd, q.laser_sd) ||
                                std::abs(p.sonar - q.sonar) >= 2.5 * std::max(p.sonar_sd, q.sonar_sd));
      if (distinct) places_.push_back(p);
    }
    // A chain (corridor -> entrance -> room ...) plus one extra edge when there are >= 4 places.
    neighbours_.resize(places_.size());
    for (std::size_t k = 0; k + 1 < places_.size(); ++k) {
      neighbours_[k].push_back(k + 1);
      neighbours_[k + 1].push_back(k);
    }
    if (places_.size() >= 4) {
      neighbours_.front().push_back(places_.size() - 1);
      neighbours_.back().push_back(0);
    }
    next_ = pickNeighbour(current_);
    startDwell();
  }

  int numPlaces() const { return static_cast<int>(places_.size()); }
  double now() const { return now_; }

  /// Advances to the next laser scan; sonar rings due before it are handed to `sonar`.
  template <typename SonarSink>
  FreeAreaReading nextScan(SonarSink&& sonar) {
    double next = now_ + 1.0 / kLaserRate;
    if (next >= next_pause_) {  // switched off: no reading at all for 30 s
      next += 30.0;
      next_sonar_ = std::max(next_sonar_, next);
      next_pause_ = next + exponential(3600.0);
      pauses_++;
    }
    while (next_sonar_ <= next) {
      const double t = next_sonar_;
      next_sonar_ += 1.0 / kSonarRate;
      if (t >= sonar_silent_from_ && t < sonar_silent_from_ + 3.0) continue;
      if (t >= sonar_silent_from_ + 3.0) sonar_silent_from_ = t + exponential(600.0);
      sonar(t, reading(level(t, /*laser=*/false), 0.8, 16));
    }
    now_ = next;
    double area = level(now_, /*laser=*/true);
    if (now_ >= occlusion_until_ && uniform_(rng_) < 0.3 / kLaserRate) {  // a person steps in view (0.3 /s)
      occlusion_until_ = now_ + 0.5 + uniform_(rng_);
      occlusion_ = 2.0 + 6.0 * uniform_(rng_);
    }
    if (now_ < occlusion_until_) area -= occlusion_;
    return reading(area, 0.5, 361);
  }

  std::size_t pauses() const { return pauses_; }

 private:
  struct Place {
    double laser, sonar;        // free-area level [m^2]
    double laser_sd, sonar_sd;  // drift std within the place [m^2]
  };

  double exponential(double mean) { return -mean * std::log(1.0 - uniform_(rng_)); }

  void startDwell() {
    dwell_end_ = now_ + 10.0 + 50.0 * uniform_(rng_);
  }

  // Place level at time t (blended over the crossing to the next place) plus the place's
  // drift, advanced to t.
  double level(double t, bool laser) {
    if (t >= dwell_end_ + kCrossing) {
      current_ = next_;
      next_ = pickNeighbour(current_);
      startDwell();
    }
    const Place& a = places_[current_];
    const Place& b = places_[next_];
    const double s = std::clamp((t - dwell_end_) / kCrossing, 0.0, 1.0);
    const double base = laser ? (1.0 - s) * a.laser + s * b.laser : (1.0 - s) * a.sonar + s * b.sonar;
    return base + (laser ? a.laser_sd : a.sonar_sd) * advance(laser ? &laser_drift_ : &sonar_drift_, t);
  }

  std::size_t pickNeighbour(std::size_t place) {
    const auto& nb = neighbours_[place];
    return nb[std::min(nb.size() - 1, static_cast<std::size_t>(uniform_(rng_) * static_cast<double>(nb.size())))];
  }

  struct Drift {
    double value = 0.0;  // unit-variance AR(1)
    double last = -1.0;  // stamp of value [s]
  };

  double advance(Drift* d, double t) {
    constexpr double kCorrelationTime = 8.0;  // [s]
    const double rho = d->last < 0.0 ? 0.0 : std::exp(-std::max(0.0, t - d->last) / kCorrelationTime);
    d->value = rho * d->value + std::sqrt(1.0 - rho * rho) * normal_(rng_);
    d->last = t;
    return d->value;
  }

  // A reading of `beams` beams at `area` plus white noise; 0.5% are unusable (too few valid
  // beams or echoes).
  FreeAreaReading reading(double area, double white_sd, std::size_t beams) {
    FreeAreaReading r;
    r.usable = uniform_(rng_) >= 0.005;
    r.area = std::max(0.1, area + white_sd * normal_(rng_));
    r.counts.total = beams;
    r.counts.returns = r.usable ? beams : 0;
    return r;
  }

  static constexpr double kCrossing = 2.0;  // [s]
  std::mt19937_64 rng_;
  std::uniform_real_distribution<double> uniform_{0.0, 1.0};
  std::normal_distribution<double> normal_{0.0, 1.0};
  std::vector<Place> places_;
  std::vector<std::vector<std::size_t>> neighbours_;
  std::size_t current_ = 0, next_ = 0;
  double now_ = 1000.0, dwell_end_ = 0.0;
  double next_sonar_ = 1000.0 + 0.0125;
  double next_pause_ = 1000.0 + 3600.0;
  double sonar_silent_from_ = 1000.0 + 600.0;
  double occlusion_until_ = 0.0, occlusion_ = 0.0;
  Drift laser_drift_, sonar_drift_;
  std::size_t pauses_ = 0;
};

struct Block {
  std::size_t observations = 0;  // cumulative, at the end of the block
  double robot_hours = 0.0;
  long rss_kib = 0, hwm_kib = 0;
  std::size_t store = 0;
  int states = 0;
  int refits = 0;
  double wall_s = 0.0, cpu_s = 0.0;      // the whole block: features, mapper, refits, filter
  double refit_s = 0.0, refit_max_s = 0.0;  // wall time in refit() (and the map install)
  double filter_s = 0.0;                 // wall time in HmmFilter::update
  long outer_steps = 0;   // EM stabilisations, summed over the block's refits
  long last_em_iterations = 0;  // EM iterations of each refit's final stabilisation, summed
  long changes = 0;       // accepted additions and removals (BIC or entropy), summed
};

double median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

}  // namespace

int main(int argc, char** argv) {
  Options opt;
  if (!parseArgs(argc, argv, &opt)) {
    usage(argv[0]);
    return 2;
  }
  if (opt.config_dir.empty()) {
    const std::string here = __FILE__;  // <repo>/bench/soak.cpp
    const std::size_t slash = here.find_last_of('/');
    opt.config_dir = (slash == std::string::npos ? std::string(".") : here.substr(0, slash)) + "/../launch/config";
  }

  // The three nodelets' shipped parameter files, parsed as the offline tool parses them.
  namespace tools = topo_em::tools;
  tools::PipelineConfig config;
  const std::pair<tools::ConfigSection, const char*> files[] = {
      {tools::ConfigSection::kFeatures, "features.yaml"},
      {tools::ConfigSection::kMapper, "mapper.yaml"},
      {tools::ConfigSection::kLocalizer, "localizer.yaml"}};
  for (const auto& f : files) {
    std::string text, error;
    const std::string path = opt.config_dir + "/" + f.second;
    if (!tools::readTextFile(path, &text, &error) || !tools::parseConfigSection(f.first, text, &config, &error)) {
      std::fprintf(stderr, "soak: %s: %s\n", path.c_str(), error.c_str());
      return 2;
    }
  }
  FeatureExtractor extractor(config.features.extractor);
  if (!extractor.ok()) {
    std::fprintf(stderr, "soak: features.yaml: %s\n", extractor.error().c_str());
    return 2;
  }
  int laser = -1, sonar = -1;
  for (std::size_t k = 0; k < config.features.extractor.sensors.size(); ++k) {
    const auto& s = config.features.extractor.sensors[k];
    if (s.kind == topo_em::core::SensorKind::kLaser && laser < 0) laser = static_cast<int>(k);
    if (s.kind == topo_em::core::SensorKind::kSonar && sonar < 0) sonar = static_cast<int>(k);
  }
  if (laser < 0 || sonar < 0) {
    std::fprintf(stderr, "soak: features.yaml needs a laser and a sonar sensor\n");
    return 2;
  }
  const std::string laser_name = config.features.extractor.sensors[static_cast<std::size_t>(laser)].name;
  const std::string sonar_name = config.features.extractor.sensors[static_cast<std::size_t>(sonar)].name;

  // The mapper nodelet's initialiseFeatures(): every feature, bounds from the extractor.
  const auto bounds = extractor.featureBounds();
  topo_em::core::OnlineMapperParams mapper_params = config.mapper.online;
  mapper_params.dynamic_em.feature_lower = bounds.first;
  mapper_params.dynamic_em.feature_upper = bounds.second;
  if (opt.store_capacity > 0) mapper_params.dynamic_em.store_capacity = opt.store_capacity;
  if (opt.refit_period > 0) config.mapper.refit_period_observations = opt.refit_period;
  if (!config.mapper.feature_lower.empty() || !config.mapper.feature_upper.empty() || !config.mapper.features.empty()) {
    std::fprintf(stderr, "soak: mapper.yaml sets features/feature_lower/feature_upper: not supported here\n");
    return 2;
  }
  const std::string problem = mapper_params.validate();
  if (!problem.empty()) {
    std::fprintf(stderr, "soak: mapper parameters: %s\n", problem.c_str());
    return 2;
  }
  OnlineMapper mapper(mapper_params, extractor.featureNames(), extractor.featureUnits());
  HmmFilter filter(config.localizer);
  const int period = config.mapper.refit_period_observations;
  const double period_s = config.mapper.refit_period;
  const topo_em::core::RefitScheduleParams schedule_params = config.mapper.refitSchedule();
  topo_em::core::RefitSchedule schedule;

  Stream stream(opt.seed, opt.places);
  std::printf("soak: %zu observations (%.1f h of robot time at %.0f Hz), %d places, seed %llu\n",
              opt.observations, static_cast<double>(opt.observations) / Stream::kLaserRate / 3600.0,
              Stream::kLaserRate, stream.numPlaces(), static_cast<unsigned long long>(opt.seed));
  std::printf("params: %s/{features,mapper,localizer}.yaml: store_capacity %zu, refit due every %d observations%s, "
              "run at growth %.2f or after %.0f s, window %.1f s, penalty_factor %.1f, max_states %d%s\n",
              opt.config_dir.c_str(), mapper_params.dynamic_em.store_capacity, period,
              period_s > 0.0 ? " (and refit_period)" : "", schedule_params.growth, schedule_params.max_interval,
              config.features.extractor.window,
              mapper_params.dynamic_em.penalty_factor, mapper_params.dynamic_em.max_states,
              opt.store_capacity > 0 || opt.refit_period > 0 ? " (OVERRIDDEN on the command line)" : "");
  std::printf("block = %zu observations; a row every %zu; RSS in MiB; cost per observation in us (block time /\n"
              "block size, its refits included); refit_ms mean and max of the block's refits; steps = EM\n"
              "stabilisations per refit, iters = EM iterations of a refit's final stabilisation, changes =\n"
              "accepted state additions/removals in the block\n\n", opt.block, opt.print_every);
  std::printf("%9s %7s %8s %8s %6s %6s %6s %10s %10s %10s %10s %8s %6s %6s %7s\n", "obs", "robot_h", "rss_MiB",
              "hwm_MiB", "store", "states", "refits", "wall_us/o", "cpu_us/o", "refit_ms", "refit_max", "hmm_us/o",
              "steps", "iters", "changes");

  std::FILE* csv = nullptr;
  if (!opt.csv.empty()) {
    csv = std::fopen(opt.csv.c_str(), "w");
    if (!csv) {
      std::fprintf(stderr, "soak: cannot write %s\n", opt.csv.c_str());
      return 2;
    }
    std::fprintf(csv, "observations,robot_hours,rss_kib,hwm_kib,store,states,refits,wall_s,cpu_s,refit_s,"
                      "refit_max_s,filter_s,outer_steps,last_em_iterations,changes\n");
  }

  std::vector<Block> blocks;
  Block cur;
  double block_wall0 = wallSeconds(), block_cpu0 = cpuSeconds();
  const double start_wall = block_wall0;
  std::size_t refits_total = 0, refits_unconverged = 0, refits_not_fitted = 0, unlikely = 0, missing_obs = 0;
  bool time_limited = false;
  Eigen::VectorXd o(extractor.numFeatures());
  auto addSonar = [&](double t, const FreeAreaReading& r) { extractor.addSonar(sonar_name, t, r); };

  for (std::size_t n = 1; n <= opt.observations; ++n) {
    const FreeAreaReading scan = stream.nextScan(addSonar);
    const double stamp = stream.now();
    extractor.addLaser(laser_name, stamp, scan);
    // The features nodelet's publish(): the Observation message carries no non-finite value.
    const topo_em::core::Observation obs = extractor.observe(stamp);
    bool any_missing = false;
    for (Eigen::Index k = 0; k < o.size(); ++k) {
      const double v = obs.values[k];
      o[k] = std::isfinite(v) ? v : std::numeric_limits<double>::quiet_NaN();
      any_missing = any_missing || !std::isfinite(v);
    }
    missing_obs += any_missing ? 1 : 0;

    // The mapper nodelet's worker: store, re-fit when its schedule says so.
    mapper.addObservation(o, stamp);
    if (schedule.observe(stamp, mapper.dynamicEm().storeSize(), schedule_params) ==
        topo_em::core::RefitSchedule::Decision::kRefit) {
      const double t0 = wallSeconds();
      const topo_em::core::FitResult fit = mapper.refit();
      ++refits_total;
      ++cur.refits;
      if (!fit.fitted) ++refits_not_fitted;
      else if (fit.hit_outer_cap || !fit.report.converged) ++refits_unconverged;
      if (fit.fitted) filter.setMap(mapper.map());  // the localizer's onMap (minus the message)
      cur.outer_steps += fit.outer_steps;
      cur.last_em_iterations += fit.report.em_iterations;
      cur.changes += fit.accepted_additions + fit.accepted_removals + fit.entropy_removals;
      const double dt = wallSeconds() - t0;
      cur.refit_s += dt;
      cur.refit_max_s = std::max(cur.refit_max_s, dt);
    }
    // The localizer nodelet's onObservation.
    if (filter.hasMap()) {
      const double t0 = wallSeconds();
      const topo_em::core::HmmUpdate u = filter.update(o);
      cur.filter_s += wallSeconds() - t0;
      unlikely += u.status == topo_em::core::HmmUpdateStatus::kAllUnlikely ? 1 : 0;
    }

    const bool last = n == opt.observations;
    if (n % opt.block == 0 || last) {
      const double w = wallSeconds(), c = cpuSeconds();
      cur.observations = n;
      cur.robot_hours = (stamp - 1000.0) / 3600.0;
      cur.wall_s = w - block_wall0;
      cur.cpu_s = c - block_cpu0;
      residentKiB(&cur.rss_kib, &cur.hwm_kib);
      cur.store = mapper.dynamicEm().storeSize();
      cur.states = mapper.hasMap() ? mapper.map().numStates() : 0;
      const std::size_t size = blocks.empty() ? n : n - blocks.back().observations;
      if (csv)
        std::fprintf(csv, "%zu,%.4f,%ld,%ld,%zu,%d,%d,%.6f,%.6f,%.6f,%.6f,%.6f,%ld,%ld,%ld\n", cur.observations,
                     cur.robot_hours, cur.rss_kib, cur.hwm_kib, cur.store, cur.states, cur.refits, cur.wall_s,
                     cur.cpu_s, cur.refit_s, cur.refit_max_s, cur.filter_s, cur.outer_steps, cur.last_em_iterations,
                     cur.changes);
      if (csv) std::fflush(csv);  // a run stopped from outside keeps its blocks
      blocks.push_back(cur);
      const bool limit = opt.max_minutes > 0.0 && w - start_wall > 60.0 * opt.max_minutes && !last;
      if (n % opt.print_every == 0 || last || blocks.size() == 1 || limit) {
        const double per = 1e6 / static_cast<double>(size);
        const double refits = std::max(1, cur.refits);
        std::printf("%9zu %7.2f %8.1f %8.1f %6zu %6d %6d %10.2f %10.2f %10.2f %10.2f %8.3f %6.1f %6.1f %7ld\n", n,
                    cur.robot_hours, cur.rss_kib / 1024.0, cur.hwm_kib / 1024.0, cur.store, cur.states, cur.refits,
                    cur.wall_s * per, cur.cpu_s * per, 1e3 * cur.refit_s / refits, 1e3 * cur.refit_max_s,
                    cur.filter_s * per, cur.outer_steps / refits, cur.last_em_iterations / refits, cur.changes);
        std::fflush(stdout);
      }
      cur = Block();
      block_wall0 = wallSeconds();
      block_cpu0 = cpuSeconds();
      if (limit) {
        time_limited = true;
        break;
      }
    }
  }
  if (csv) std::fclose(csv);

  // Summary. "Full" blocks: the store at capacity for the whole block (the steady state).
  const std::size_t done = blocks.empty() ? 0 : blocks.back().observations;
  std::vector<double> cost_all, cost_full, cpu_full;
  long rss_max = 0;
  std::size_t full_from = 0;
  for (std::size_t b = 0; b < blocks.size(); ++b) {
    const std::size_t size = blocks[b].observations - (b ? blocks[b - 1].observations : 0);
    const double us = 1e6 * blocks[b].wall_s / static_cast<double>(size);
    cost_all.push_back(us);
    rss_max = std::max(rss_max, blocks[b].rss_kib);
    const bool full_before = b > 0 && blocks[b - 1].store >= mapper_params.dynamic_em.store_capacity;
    if (full_before && size == opt.block) {
      if (full_from == 0) full_from = blocks[b - 1].observations;
      cost_full.push_back(us);
      cpu_full.push_back(1e6 * blocks[b].cpu_s / static_cast<double>(size));
    }
  }
  std::printf("\nsummary: %zu observations (%.2f h robot time, %zu switch-offs) in %.1f s wall%s\n", done,
              blocks.empty() ? 0.0 : blocks.back().robot_hours, stream.pauses(), wallSeconds() - start_wall,
              time_limited ? " -- STOPPED AT THE --max-minutes LIMIT, not the full run" : "");
  std::printf("refits: %zu (not fitted %zu, unconverged %zu); final states %d; observations with a missing feature "
              "%zu; filter steps all-unlikely %zu\n",
              refits_total, refits_not_fitted, refits_unconverged, blocks.empty() ? 0 : blocks.back().states,
              missing_obs, unlikely);
  if (!blocks.empty()) {
    std::printf("RSS [MiB]: first %.1f, max %.1f, last %.1f (peak VmHWM %.1f)\n", blocks.front().rss_kib / 1024.0,
                rss_max / 1024.0, blocks.back().rss_kib / 1024.0, blocks.back().hwm_kib / 1024.0);
    std::printf("wall us per observation, all blocks: first %.2f, median %.2f, max %.2f\n", cost_all.front(),
                median(cost_all), *std::max_element(cost_all.begin(), cost_all.end()));
  }
  if (!cost_full.empty()) {
    std::printf("store full (from observation %zu), %zu blocks: wall us/obs first %.2f, median %.2f, max %.2f, "
                "last %.2f; cpu us/obs median %.2f\n",
                full_from, cost_full.size(), cost_full.front(), median(cost_full),
                *std::max_element(cost_full.begin(), cost_full.end()), cost_full.back(), median(cpu_full));
  }
  return 0;
}
