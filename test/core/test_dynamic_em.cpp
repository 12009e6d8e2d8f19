// Dynamic EM (dynamic_em.h): number of states, ids, store, init modes, entropy modes, determinism.
#include "topo_em/core/dynamic_em.h"
#include "topo_em/core/features.h"
#include "topo_em/core/online_mapper.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <random>
#include <set>

#include <gtest/gtest.h>

#include "places_stream.h"

using namespace topo_em::core;

namespace {

const double kNaN = std::numeric_limits<double>::quiet_NaN();

using topo_em::test::params2d;
using topo_em::test::Places;

void feed(DynamicEm* d, Places* pl, int t, int num_places, int first_place = 0, double t0 = 0.0) {
  for (int i = 0; i < t; ++i) d->addObservation(pl->draw(first_place + (i / 50) % num_places), t0 + 0.1 * i);
}

using topo_em::test::nearest;

void expectThreePlaces(const DynamicEm& d, const Places& pl, int first_place = 0) {
  const TopoMap m = d.map();
  EXPECT_EQ(m.validate(), "");
  ASSERT_EQ(m.numStates(), 3);
  std::set<int> matched;
  for (int p = first_place; p < first_place + 3; ++p) {
    const auto nd = nearest(m, pl.mu[static_cast<std::size_t>(p)], pl.sd);
    EXPECT_LT(nd.second, 0.3) << "place " << p;  // mean within 0.3 sd of the place
    matched.insert(nd.first);
  }
  EXPECT_EQ(matched.size(), 3u);
}

}  // namespace

TEST(DynamicEmParams, Validate) {
  EXPECT_EQ(params2d().validate(), "");
  EXPECT_NE(DynamicEmParams().validate(), "");  // no bounds: M unknown
  DynamicEmParams p = params2d();
  p.entropy_mode = EntropyMode::Paper;  // the default H_min > 0 is meaningless for (13)
  EXPECT_NE(p.validate().find("paper"), std::string::npos);
  p.entropy_threshold = -5.0;
  EXPECT_EQ(p.validate(), "");
  // Bounds EM can use (em.h usableFeatureBounds): |bound| <= 1e100, span >= 1e-100.
  p = params2d();
  p.feature_upper[1] = 1e100;
  EXPECT_EQ(p.validate(), "");
  p.feature_upper[1] = 1.01e100;
  EXPECT_NE(p.validate().find("feature bounds"), std::string::npos);
  p.feature_upper[1] = 0.99e-100;
  EXPECT_NE(p.validate().find("feature bounds"), std::string::npos);
  p = params2d();
  p.em.resolution_fraction = 2.2250738585072014e-308;  // the floor would square to 0
  EXPECT_NE(p.validate().find("resolution_fraction"), std::string::npos);
  p = params2d();
  p.search_period = 0;
  EXPECT_NE(p.validate().find("search_period"), std::string::npos);
  p = params2d();
  p.search_fraction = 0.0;
  EXPECT_NE(p.validate().find("search_fraction"), std::string::npos);
  p.search_fraction = 1.5;
  EXPECT_NE(p.validate().find("search_fraction"), std::string::npos);
  p = params2d();
  p.novelty_observations = 0;
  EXPECT_NE(p.validate().find("novelty_observations"), std::string::npos);
  p = params2d();
  p.feature_upper[1] = -1.0;
  EXPECT_NE(p.validate(), "");
  DynamicEm bad(p);
  bad.addObservation(Eigen::Vector2d(1, 1), 0.0);
  const FitResult r = bad.refit();
  EXPECT_FALSE(r.fitted);
  EXPECT_NE(r.message.find("invalid"), std::string::npos);
}

TEST(DynamicEm, ThreePlacesAtOneThousandObservations) {
  DynamicEm d(params2d());
  Places pl(7);
  feed(&d, &pl, 1000, 3);
  const FitResult r = d.refit();
  ASSERT_TRUE(r.fitted);
  EXPECT_EQ(r.num_states, 3);
  EXPECT_TRUE(r.stopped_by_oscillation);
  EXPECT_FALSE(r.hit_outer_cap);
  EXPECT_EQ(r.accepted_additions, 2);  // from N0 = 1
  EXPECT_GE(r.rejected_additions, 1);  // the 4th state was tried and refused
  expectThreePlaces(d, pl);
}

// 100x the data, all of it in the store: BIC's log t penalty keeps the 4th state out.
TEST(DynamicEm, ThreePlacesAtOneHundredThousandObservations) {
  DynamicEmParams p = params2d();
  p.store_capacity = 100000;
  DynamicEm d(p);
  Places pl(8);
  feed(&d, &pl, 100000, 3);
  const FitResult r = d.refit();
  ASSERT_TRUE(r.fitted);
  EXPECT_EQ(r.report.observations_used, 100000u);
  EXPECT_EQ(r.num_states, 3);
  EXPECT_GE(r.rejected_additions, 1);
  expectThreePlaces(d, pl);
}

// Too many initial states: spurious splits have high entropy; the BIC-checked removal merges them.
TEST(DynamicEm, TooManyInitialStatesAreRemoved) {
  DynamicEmParams p = params2d();
  p.initial_states = 6;
  DynamicEm d(p);
  Places pl(9);
  feed(&d, &pl, 1500, 3);
  const FitResult r = d.refit();
  ASSERT_TRUE(r.fitted);
  EXPECT_EQ(r.num_states, 3);
  EXPECT_EQ(r.accepted_removals + r.entropy_removals - r.accepted_additions, 3);
  expectThreePlaces(d, pl);
}

TEST(DynamicEm, EachInitModeFindsThePlaces) {
  for (NewStateInit mode : {NewStateInit::Combination, NewStateInit::Uniform, NewStateInit::PoorlyRepresented}) {
    DynamicEmParams p = params2d();
    p.new_state_init = mode;
    p.initial_states = mode == NewStateInit::Combination ? 2 : 1;
    p.seed = 3;
    DynamicEm d(p);
    Places pl(10);
    feed(&d, &pl, 1200, 3);
    const FitResult r = d.refit();
    ASSERT_TRUE(r.fitted) << toString(mode);
    EXPECT_EQ(r.num_states, 3) << toString(mode);
    EXPECT_GE(r.accepted_additions + r.rejected_additions, 1) << toString(mode);
    EXPECT_EQ(r.init_fallbacks, 0) << toString(mode);
    expectThreePlaces(d, pl);
  }
  // Combination needs two means: from one state it falls back (counted) and still gets there.
  DynamicEmParams p = params2d();
  p.new_state_init = NewStateInit::Combination;
  DynamicEm d(p);
  Places pl(10);
  feed(&d, &pl, 1200, 3);
  const FitResult r = d.refit();
  EXPECT_GE(r.init_fallbacks, 1);
  EXPECT_EQ(r.num_states, 3);
}

TEST(DynamicEm, IdsStableAcrossRefitsAndNeverReused) {
  DynamicEmParams p = params2d();
  p.store_capacity = 1500;
  DynamicEm d(p);
  Places pl(11);
  feed(&d, &pl, 1500, 3);
  ASSERT_TRUE(d.refit().fitted);
  const TopoMap m1 = d.map();
  ASSERT_EQ(m1.numStates(), 3);
  std::set<std::uint32_t> seen;
  for (const MapState& s : m1.states) seen.insert(s.id);

  // More of the same places (half the store replaced): every place keeps its id.
  feed(&d, &pl, 750, 3, 0, 150.0);
  const FitResult r2 = d.refit();
  ASSERT_TRUE(r2.fitted);
  const TopoMap m2 = d.map();
  ASSERT_EQ(m2.numStates(), 3);
  for (int place = 0; place < 3; ++place) {
    const auto a = nearest(m1, pl.mu[static_cast<std::size_t>(place)], pl.sd);
    const auto b = nearest(m2, pl.mu[static_cast<std::size_t>(place)], pl.sd);
    EXPECT_EQ(m1.states[static_cast<std::size_t>(a.first)].id, m2.states[static_cast<std::size_t>(b.first)].id);
  }
  EXPECT_TRUE(r2.added_ids.empty());
  EXPECT_TRUE(r2.removed_ids.empty());

  // The robot leaves place 0 for good and discovers place 3; the store forgets place 0.
  const std::uint32_t id0 = m2.states[static_cast<std::size_t>(nearest(m2, pl.mu[0], pl.sd).first)].id;
  feed(&d, &pl, 1500, 3, 1, 300.0);
  const FitResult r3 = d.refit();
  ASSERT_TRUE(r3.fitted);
  const TopoMap m3 = d.map();
  expectThreePlaces(d, pl, 1);
  EXPECT_EQ(m3.indexOf(id0), -1);
  EXPECT_NE(std::find(r3.removed_ids.begin(), r3.removed_ids.end(), id0), r3.removed_ids.end());
  for (int place = 1; place < 3; ++place) {  // survivors keep their ids
    const auto a = nearest(m2, pl.mu[static_cast<std::size_t>(place)], pl.sd);
    const auto b = nearest(m3, pl.mu[static_cast<std::size_t>(place)], pl.sd);
    EXPECT_EQ(m2.states[static_cast<std::size_t>(a.first)].id, m3.states[static_cast<std::size_t>(b.first)].id);
  }
  const std::uint32_t id3 = m3.states[static_cast<std::size_t>(nearest(m3, pl.mu[3], pl.sd).first)].id;
  EXPECT_EQ(seen.count(id3), 0u);  // a new id, not a reused one
  for (std::uint32_t id : r3.added_ids) EXPECT_EQ(seen.count(id), 0u);
  EXPECT_GT(id3, *seen.rbegin());
}

TEST(DynamicEm, DeterministicBitForBit) {
  auto run = [](std::uint64_t seed) {
    DynamicEmParams p = params2d();
    p.seed = seed;
    p.new_state_init = NewStateInit::Uniform;
    DynamicEm d(p);
    Places pl(12);
    feed(&d, &pl, 2000, 3);
    d.refit();
    feed(&d, &pl, 300, 3, 0, 200.0);
    d.refit();
    return d;
  };
  const DynamicEm a = run(5), b = run(5);
  const TopoMap ma = a.map(), mb = b.map();
  ASSERT_EQ(ma.numStates(), mb.numStates());
  for (int j = 0; j < ma.numStates(); ++j) {
    const MapState &sa = ma.states[static_cast<std::size_t>(j)], &sb = mb.states[static_cast<std::size_t>(j)];
    EXPECT_EQ(sa.id, sb.id);
    EXPECT_EQ(std::memcmp(&sa.weight, &sb.weight, sizeof(double)), 0);
    EXPECT_EQ(std::memcmp(sa.mean.data(), sb.mean.data(), sizeof(double) * 2), 0);
    EXPECT_EQ(std::memcmp(sa.covariance.data(), sb.covariance.data(), sizeof(double) * 4), 0);
    EXPECT_EQ(std::memcmp(&sa.entropy, &sb.entropy, sizeof(double)), 0);
  }
  const Eigen::MatrixXd ra = a.storeResponsibilities(), rb = b.storeResponsibilities();
  EXPECT_EQ(std::memcmp(ra.data(), rb.data(), sizeof(double) * static_cast<std::size_t>(ra.size())), 0);
}

TEST(DynamicEm, EntropyModesMatchTheirDefinitions) {
  for (EntropyMode mode : {EntropyMode::Normalized, EntropyMode::Paper}) {
    DynamicEmParams p = params2d();
    p.entropy_mode = mode;
    if (mode == EntropyMode::Paper) p.entropy_threshold = -1e9;  // never removes: BIC decides
    DynamicEm d(p);
    Places pl(13);
    feed(&d, &pl, 1000, 3);
    ASSERT_TRUE(d.refit().fitted);
    const TopoMap m = d.map();
    EXPECT_EQ(m.entropy_mode, toString(mode));
    EXPECT_EQ(m.numStates(), 3);
    const Eigen::MatrixXd w = d.storeResponsibilities();
    const Eigen::VectorXd h = mode == EntropyMode::Paper ? paperEntropy(w) : normalizedEntropy(w);
    for (int j = 0; j < m.numStates(); ++j) {
      EXPECT_DOUBLE_EQ(m.states[static_cast<std::size_t>(j)].entropy, h[j]);
      EXPECT_NEAR(m.states[static_cast<std::size_t>(j)].observation_count, w.col(j).sum(), 1e-9);
    }
    if (mode == EntropyMode::Normalized) {  // ~1000/3 observations per place: H ~ log 333
      for (const MapState& s : m.states) EXPECT_NEAR(std::exp(s.entropy), s.observation_count, 0.05 * s.observation_count);
    }
  }
}

// setParams with another entropy mode: the entropies map() reports are at once those of the
// new mode, bit for bit the ones of a mapper run in that mode from the start. Thresholds that
// never remove a state make the two runs fit the same states, so only the mode differs.
TEST(DynamicEm, SetParamsRecomputesEntropiesInTheNewMode) {
  DynamicEmParams normalized = params2d();
  normalized.entropy_threshold = -1.0;  // H in [0, log t]: never <= -1
  DynamicEmParams paper = params2d();
  paper.entropy_mode = EntropyMode::Paper;
  paper.entropy_threshold = -1e9;  // H = sum w log w >= -t / e: never below
  DynamicEm a(normalized), b(paper);
  Places pa(31), pb(31);
  // Places 4-5 sd apart: some observations are shared, so the paper entropy is not 0.
  pa.sd = pb.sd = Eigen::Vector2d(7.0, 100.0);
  feed(&a, &pa, 1000, 3);
  feed(&b, &pb, 1000, 3);
  ASSERT_TRUE(a.refit().fitted);
  ASSERT_TRUE(b.refit().fitted);
  const TopoMap a0 = a.map(), b0 = b.map();
  ASSERT_EQ(a0.numStates(), 3);
  ASSERT_EQ(b0.numStates(), 3);
  for (std::size_t j = 0; j < 3; ++j)
    ASSERT_EQ(std::memcmp(a0.states[j].mean.data(), b0.states[j].mean.data(), sizeof(double) * 2), 0) << "state " << j;
  // The two modes differ here (normalised ~log 333 > 0, paper < 0): a stale value shows.
  for (std::size_t j = 0; j < 3; ++j) {
    ASSERT_GT(a0.states[j].entropy, 5.0);
    ASSERT_LT(b0.states[j].entropy, 0.0);
  }

  ASSERT_EQ(a.setParams(paper), "");
  const TopoMap a1 = a.map();
  EXPECT_EQ(a1.entropy_mode, "paper");
  const Eigen::VectorXd h = paperEntropy(a.storeResponsibilities());
  for (std::size_t j = 0; j < 3; ++j) {
    EXPECT_EQ(std::memcmp(&a1.states[j].entropy, &b0.states[j].entropy, sizeof(double)), 0) << "state " << j;
    EXPECT_DOUBLE_EQ(a1.states[j].entropy, h[static_cast<Eigen::Index>(j)]);
    EXPECT_EQ(a1.states[j].observation_count, a0.states[j].observation_count);
  }
  // Back: the original values, and a change of another parameter leaves them alone.
  ASSERT_EQ(a.setParams(normalized), "");
  DynamicEmParams tuned = normalized;
  tuned.penalty_factor = 2.0;
  ASSERT_EQ(a.setParams(tuned), "");
  for (std::size_t j = 0; j < 3; ++j)
    EXPECT_EQ(std::memcmp(&a.map().states[j].entropy, &a0.states[j].entropy, sizeof(double)), 0) << "state " << j;

  // Observations stored after the refit do not enter: the entropies stay those of the fit
  // (as observation_count does), which b, fitted in paper mode, still reports too.
  feed(&a, &pa, 200, 3, 0, 1000.0);
  feed(&b, &pb, 200, 3, 0, 1000.0);
  ASSERT_EQ(a.setParams(paper), "");
  for (std::size_t j = 0; j < 3; ++j)
    EXPECT_EQ(std::memcmp(&a.map().states[j].entropy, &b.map().states[j].entropy, sizeof(double)), 0) << "state " << j;

  // A loaded map has no refit behind it: its entropies come from the store in the new mode.
  DynamicEm c(normalized);
  Places pc(31);
  pc.sd = pa.sd;
  feed(&c, &pc, 1000, 3);
  ASSERT_EQ(c.setMap(a0), "");
  ASSERT_EQ(c.setParams(paper), "");
  const Eigen::VectorXd hc = paperEntropy(c.storeResponsibilities());
  for (std::size_t j = 0; j < 3; ++j) EXPECT_DOUBLE_EQ(c.map().states[j].entropy, hc[static_cast<Eigen::Index>(j)]);
}

// A map saved in the other entropy mode (TopoMap::entropy_mode): setMap recomputes its
// entropies from the store in the mapper's mode, as setParams does. They were kept as loaded:
// paper entropies (< 0) reported as normalised ones until the next refit.
TEST(DynamicEm, SetMapRecomputesEntropiesOfAMapInTheOtherMode) {
  DynamicEmParams paper = params2d();
  paper.entropy_mode = EntropyMode::Paper;
  paper.entropy_threshold = -1e9;
  DynamicEm b(paper);
  Places pb(31);
  pb.sd = Eigen::Vector2d(7.0, 100.0);
  feed(&b, &pb, 1000, 3);
  ASSERT_TRUE(b.refit().fitted);
  const TopoMap saved = b.map();
  ASSERT_EQ(saved.entropy_mode, "paper");
  ASSERT_EQ(saved.numStates(), 3);
  for (const MapState& s : saved.states) ASSERT_LT(s.entropy, 0.0);

  DynamicEmParams normalized = params2d();
  normalized.entropy_threshold = -1.0;
  DynamicEm c(normalized);
  Places pc(32);
  pc.sd = pb.sd;
  feed(&c, &pc, 1000, 3);
  ASSERT_EQ(c.setMap(saved), "");
  const TopoMap loaded = c.map();
  EXPECT_EQ(loaded.entropy_mode, "normalized");
  const Eigen::VectorXd h = normalizedEntropy(c.storeResponsibilities());
  for (std::size_t j = 0; j < 3; ++j) {
    EXPECT_DOUBLE_EQ(loaded.states[j].entropy, h[static_cast<Eigen::Index>(j)]) << "state " << j;
    EXPECT_GT(loaded.states[j].entropy, 5.0) << "state " << j;  // ~log 333
    EXPECT_EQ(loaded.states[j].id, saved.states[j].id);
  }
  // The same mode: the map's own entropies stay, bit for bit.
  DynamicEm d(paper);
  feed(&d, &pc, 1000, 3);
  ASSERT_EQ(d.setMap(saved), "");
  for (std::size_t j = 0; j < 3; ++j)
    EXPECT_EQ(std::memcmp(&d.map().states[j].entropy, &saved.states[j].entropy, sizeof(double)), 0) << "state " << j;
}

// The covariance type reaches every fit and the map: a diagonal map's covariances are exactly
// diagonal, a tied map's states share one covariance, map() names the type, and a loaded map
// keeps its own type until the next refit constrains it. The places have a common diagonal
// covariance, so every type finds the three.
TEST(DynamicEm, CovarianceTypeShapesTheMapAndNamesIt) {
  TopoMap full_map;
  {
    DynamicEm d(params2d());
    Places pl(7);
    feed(&d, &pl, 1000, 3);
    ASSERT_TRUE(d.refit().fitted);
    full_map = d.map();
    EXPECT_EQ(full_map.covariance_type, "full");
    EXPECT_NE(full_map.states[0].covariance(0, 1), 0.0);
  }
  for (CovarianceType type : {CovarianceType::Diagonal, CovarianceType::Tied, CovarianceType::TiedDiagonal}) {
    DynamicEmParams p = params2d();
    p.em.covariance_type = type;
    DynamicEm d(p);
    Places pl(7);
    feed(&d, &pl, 1000, 3);
    const FitResult r = d.refit();
    ASSERT_TRUE(r.fitted);
    EXPECT_EQ(r.num_states, 3) << toString(type);
    expectThreePlaces(d, pl);
    const TopoMap m = d.map();
    EXPECT_EQ(m.covariance_type, toString(type));
    for (const MapState& s : m.states) {
      if (type != CovarianceType::Tied) {
        EXPECT_EQ(s.covariance(0, 1), 0.0) << toString(type);
      }
      if (type != CovarianceType::Diagonal) {
        EXPECT_EQ(std::memcmp(s.covariance.data(), m.states[0].covariance.data(), 4 * sizeof(double)), 0)
            << toString(type);
      }
    }
    // The per-feature spread of a place (sd 2 and 30) comes out of the shared / diagonal fit too.
    EXPECT_NEAR(std::sqrt(m.states[0].covariance(0, 0)), 2.0, 0.3) << toString(type);
    EXPECT_NEAR(std::sqrt(m.states[0].covariance(1, 1)), 30.0, 4.0) << toString(type);
    // A full map loaded here is full until the next refit makes it this type.
    ASSERT_EQ(d.setMap(full_map), "");
    EXPECT_EQ(d.map().covariance_type, "full");
    EXPECT_EQ(d.map().validate(), "");
    ASSERT_TRUE(d.refit().fitted);
    EXPECT_EQ(d.map().covariance_type, toString(type));
    EXPECT_EQ(d.map().validate(), "");
    if (type != CovarianceType::Tied) {
      EXPECT_EQ(d.map().states[0].covariance(0, 1), 0.0);
    }
  }
}

// A loaded map of 3 places into a mapper whose max_states is 2: the next refit brings N down
// to the cap, removing the state whose loss costs least (as the removal trial chooses), and
// says so; the two places kept are still where they were. Before, the cap only stopped
// additions, and 3 states (3 real places, so no removal passed BIC) stayed.
TEST(DynamicEm, RefitEnforcesMaxStatesOnALoadedMap) {
  DynamicEm full(params2d());
  Places pl(7);
  feed(&full, &pl, 1000, 3);
  ASSERT_TRUE(full.refit().fitted);
  const TopoMap saved = full.map();
  ASSERT_EQ(saved.numStates(), 3);

  DynamicEmParams p = params2d();
  p.max_states = 2;
  DynamicEm d(p);
  Places same(7);
  feed(&d, &same, 1000, 3);
  ASSERT_EQ(d.setMap(saved), "");
  ASSERT_EQ(d.map().numStates(), 3);
  const FitResult r = d.refit();
  ASSERT_TRUE(r.fitted);
  EXPECT_EQ(r.num_states, 2);
  EXPECT_EQ(r.max_states_removals, 1);
  EXPECT_EQ(r.accepted_additions, 0);
  const TopoMap m = d.map();
  EXPECT_EQ(m.validate(), "");
  ASSERT_EQ(m.numStates(), 2);
  // A survivor still on its place keeps its id (the removed place's observations join the
  // other survivor, which moves and may overlap its old self too little to keep its own).
  int kept = 0;
  for (const MapState& s : m.states) {
    const int k = saved.indexOf(s.id);
    if (k < 0) continue;
    for (int place = 0; place < 3; ++place)
      if ((s.mean - pl.mu[static_cast<std::size_t>(place)]).cwiseQuotient(pl.sd).norm() < 0.3 &&
          (saved.states[static_cast<std::size_t>(k)].mean - s.mean).cwiseQuotient(pl.sd).norm() < 0.1)
        ++kept;
  }
  EXPECT_GE(kept, 1);
  EXPECT_GE(r.removed_ids.size(), 1u);
}

// The mapper's map (states and transitions, cached at the refit) follows setParams too.
TEST(OnlineMapper, SetParamsRecomputesEntropiesInTheNewMode) {
  OnlineMapperParams normalized;
  normalized.dynamic_em = params2d();
  normalized.dynamic_em.entropy_threshold = -1.0;
  OnlineMapperParams paper = normalized;
  paper.dynamic_em.entropy_mode = EntropyMode::Paper;
  paper.dynamic_em.entropy_threshold = -1e9;
  const std::vector<std::string> names{"area", "area_variance"}, units{"m^2", "m^4"};
  OnlineMapper a(normalized, names, units), b(paper, names, units);
  Places pa(32), pb(32);
  pa.sd = pb.sd = Eigen::Vector2d(7.0, 100.0);
  for (int i = 0; i < 1000; ++i) {
    a.addObservation(pa.draw((i / 50) % 3), 0.1 * i);
    b.addObservation(pb.draw((i / 50) % 3), 0.1 * i);
  }
  ASSERT_TRUE(a.refit().fitted);
  ASSERT_TRUE(b.refit().fitted);
  ASSERT_EQ(a.map().numStates(), 3);
  ASSERT_EQ(b.map().numStates(), 3);
  const Eigen::MatrixXd transitions = a.map().transitions;
  ASSERT_EQ(a.setParams(paper), "");
  EXPECT_EQ(a.map().entropy_mode, "paper");
  for (std::size_t j = 0; j < 3; ++j) {
    EXPECT_LT(b.map().states[j].entropy, 0.0);
    EXPECT_EQ(std::memcmp(&a.map().states[j].entropy, &b.map().states[j].entropy, sizeof(double)), 0) << "state " << j;
  }
  EXPECT_EQ(a.map().transitions, transitions);
}

// A place represented by a handful of observations: BIC alone would add a state for 8 far
// observations (their likelihood gain is huge); H_min = log 20 refuses a state with exp(H) ~ 8.
TEST(DynamicEm, StateWithFewObservationsRefusedByEntropy) {
  for (double h_min : {std::log(20.0), 0.0}) {
    DynamicEmParams p = params2d();
    p.entropy_threshold = h_min;
    p.search_period = 1;  // the search itself is under test, at every re-fit
    DynamicEm d(p);
    Places pl(14);
    feed(&d, &pl, 900, 3);
    ASSERT_TRUE(d.refit().fitted);
    ASSERT_EQ(d.map().numStates(), 3);
    for (int i = 0; i < 8; ++i) d.addObservation(pl.draw(3), 100.0 + i);
    const FitResult r = d.refit();
    if (h_min > 0.0) {
      EXPECT_EQ(r.num_states, 3);
      EXPECT_GE(r.rejected_additions, 1);
      for (const MapState& s : d.map().states) EXPECT_GT(s.entropy, h_min);
    } else {
      EXPECT_EQ(r.num_states, 4);
      const auto nd = nearest(d.map(), pl.mu[3], pl.sd);
      EXPECT_LT(nd.second, 1.0);
      EXPECT_NEAR(d.map().states[static_cast<std::size_t>(nd.first)].observation_count, 8.0, 0.5);
    }
  }
}

TEST(DynamicEm, BoundedStoreOnline) {
  DynamicEmParams p = params2d();
  p.store_capacity = 2000;
  DynamicEm d(p);
  Places pl(15);
  int iterations_first = 0;
  for (int chunk = 0; chunk < 10; ++chunk) {
    feed(&d, &pl, 5000, 3, 0, chunk * 500.0);
    const FitResult r = d.refit();
    ASSERT_TRUE(r.fitted);
    EXPECT_EQ(r.report.observations_used, 2000u);  // cost bounded by the capacity
    EXPECT_EQ(r.num_states, 3);
    if (chunk == 0) iterations_first = r.outer_steps;
    else EXPECT_LT(r.outer_steps, iterations_first);  // warm start: no growth from N0 again
  }
  EXPECT_EQ(d.storeSize(), 2000u);
  EXPECT_EQ(d.observationsReceived(), 50000u);
  EXPECT_EQ(d.observationsEvicted(), 48000u);
  const Eigen::VectorXd st = d.storeStamps();
  ASSERT_EQ(st.size(), 2000);
  for (Eigen::Index i = 1; i < st.size(); ++i) EXPECT_LT(st[i - 1], st[i]);
  EXPECT_NEAR(st[st.size() - 1], 9 * 500.0 + 0.1 * 4999, 1e-9);
  const Eigen::MatrixXd w = d.storeResponsibilities();
  ASSERT_EQ(w.rows(), 2000);
  ASSERT_EQ(w.cols(), 3);
  for (Eigen::Index i = 0; i < w.rows(); ++i) EXPECT_NEAR(w.row(i).sum(), 1.0, 1e-12);
  // After more data without a refit, the store responsibilities follow the store.
  feed(&d, &pl, 10, 3, 0, 1e5);
  EXPECT_EQ(d.storeResponsibilities().rows(), 2000);
}

TEST(DynamicEm, BadInputCountedNeverStored) {
  DynamicEm d(params2d());
  d.addObservation(Eigen::Vector3d(1, 2, 3), 0.0);                 // wrong size
  d.addObservation(Eigen::Vector2d(kNaN, kNaN), 0.0);              // nothing observed
  d.addObservation(Eigen::Vector2d(std::numeric_limits<double>::infinity(), kNaN), 0.0);
  d.addObservation(Eigen::Vector2d(5.0, -std::numeric_limits<double>::infinity()), 0.0);
  d.addObservation(Eigen::Vector2d(500.0, 10.0), 0.0);             // outside the bounds: kept
  d.addObservation(Eigen::Vector2d(5.0, 10.0), kNaN);              // no time: dropped
  d.addObservation(Eigen::Vector2d(5.0, 10.0), std::numeric_limits<double>::infinity());
  EXPECT_EQ(d.observationsReceived(), 7u);
  EXPECT_EQ(d.observationsDropped(), 5u);
  EXPECT_EQ(d.nonFiniteValues(), 2u);
  EXPECT_EQ(d.outOfBoundsValues(), 1u);
  EXPECT_EQ(d.storeSize(), 2u);
  const FitResult r = d.refit();  // 2 < min_observations
  EXPECT_FALSE(r.fitted);
  EXPECT_NE(r.message.find("usable"), std::string::npos);
  EXPECT_EQ(d.map().numStates(), 0);
  EXPECT_EQ(d.responsibilities(Eigen::Vector2d(1, 1)).size(), 0);
}

// A value further than ten spans outside its bounds (em.h inUsableRange) is no reading: it
// is stored as missing and counted, and responsibilities() takes it the same way. One within
// that range but outside the bounds is kept (counted as before).
TEST(DynamicEm, ValuesFarOutsideTheBoundsAreMissing) {
  DynamicEm d(params2d());  // [0, 100] x [0, 1000]: used up to 1100 and 11000
  d.addObservation(Eigen::Vector2d(1100.5, 10.0), 0.0);
  d.addObservation(Eigen::Vector2d(-std::numeric_limits<double>::max(), 1e300), 0.0);  // nothing left
  d.addObservation(Eigen::Vector2d(1099.0, 10.0), 0.0);
  EXPECT_EQ(d.outOfRangeValues(), 3u);
  EXPECT_EQ(d.outOfBoundsValues(), 1u);
  EXPECT_EQ(d.observationsDropped(), 1u);
  EXPECT_EQ(d.storeSize(), 2u);
  Places pl(5);
  feed(&d, &pl, 1000, 3);
  ASSERT_TRUE(d.refit().fitted);
  EXPECT_EQ(d.map().validate(), "");
  const Eigen::VectorXd far = d.responsibilities(Eigen::Vector2d(1e5, 600.0));
  const Eigen::VectorXd missing = d.responsibilities(Eigen::Vector2d(kNaN, 600.0));
  ASSERT_EQ(far.size(), missing.size());
  EXPECT_EQ(far, missing);
  EXPECT_EQ(d.outOfRangeValues(), 3u);  // a query is not an observation
}

TEST(DynamicEm, DegenerateStoreGivesOneFiniteState) {
  DynamicEm d(params2d());
  for (int i = 0; i < 500; ++i) d.addObservation(Eigen::Vector2d(42.0, 420.0), i);
  const FitResult r = d.refit();
  ASSERT_TRUE(r.fitted);
  const TopoMap m = d.map();
  EXPECT_EQ(m.validate(), "");
  EXPECT_EQ(m.numStates(), 1);
  EXPECT_GT(r.covariance_floors, 0u);
  EXPECT_NEAR(m.states[0].mean[0], 42.0, 1e-9);
  EXPECT_TRUE(d.responsibilities(Eigen::Vector2d(42.0, kNaN)).allFinite());
}

TEST(DynamicEm, ThirtyPercentMissingStillThreePlaces) {
  DynamicEm d(params2d());
  Places pl(16);
  std::mt19937_64 rng(4);
  std::bernoulli_distribution drop(0.3);
  for (int i = 0; i < 2000; ++i) {
    Eigen::VectorXd o = pl.draw((i / 50) % 3);
    for (int k = 0; k < 2; ++k)
      if (drop(rng)) o[k] = kNaN;
    d.addObservation(o, 0.1 * i);
  }
  const FitResult r = d.refit();
  ASSERT_TRUE(r.fitted);
  EXPECT_GT(r.last_em.incomplete_observations, 700u);
  expectThreePlaces(d, pl);
  const Eigen::VectorXd w = d.responsibilities(Eigen::Vector2d(kNaN, 600.0));  // only the variance seen
  ASSERT_EQ(w.size(), 3);
  EXPECT_GT(w.maxCoeff(), 0.99);
  EXPECT_NEAR(w.sum(), 1.0, 1e-12);
}

TEST(DynamicEm, AddedStateSplitsTwoMergedPlacesBesideAnOutlierState) {
  // Places P and Q differ along feature 0 only; the few windows straddling them (the robot
  // crossing a door) lie far off along feature 1 and have a state of their own. The warm
  // start is the map the first fits made (as the pipeline's A/C merge): one state merging P
  // and Q, one for the outliers. The outliers make the store's scale along feature 1 ~500x a
  // place's spread, so a new state shaped like the whole store (diag(scale^2)) is e^-6 less
  // dense than the merged state even at P's centre: EM gave it only outliers, every addition
  // was refused and P, Q stayed merged. Started with the shape of the state it is carved
  // from, the new state takes one place and the refit separates them.
  std::mt19937_64 rng(11);
  std::normal_distribution<double> g;
  const Eigen::Vector3d p_mu(20, 1.0, 5.0), q_mu(60, 1.0, 5.0), sd(2.0, 0.1, 0.5);
  DynamicEmParams par;
  par.feature_lower = Eigen::Vector3d(0, 0, 0);
  par.feature_upper = Eigen::Vector3d(100, 1000, 10);
  par.penalty_factor = 5.0;
  DynamicEm d(par);
  std::vector<Eigen::Vector3d> merged, outliers;
  double stamp = 0.0;
  for (int visit = 0; visit < 4; ++visit) {
    for (int i = 0; i < 100; ++i) {
      const Eigen::Vector3d& mu = visit % 2 == 0 ? p_mu : q_mu;
      merged.push_back(mu + sd.cwiseProduct(Eigen::Vector3d(g(rng), g(rng), g(rng))));
      d.addObservation(merged.back(), stamp += 0.05);
    }
    for (int k = 0; k < 8; ++k) {
      outliers.push_back(Eigen::Vector3d(40 + 8 * g(rng), 300 + 100 * g(rng), 5 + 2 * g(rng)));
      d.addObservation(outliers.back(), stamp += 0.05);
    }
  }
  auto stateOf = [](const std::vector<Eigen::Vector3d>& obs, std::uint32_t id, double weight) {
    MapState s;
    s.id = id;
    s.weight = weight;
    s.mean = Eigen::Vector3d::Zero();
    for (const auto& o : obs) s.mean += o;
    s.mean /= static_cast<double>(obs.size());
    s.covariance = Eigen::Matrix3d::Zero();
    for (const auto& o : obs) s.covariance += (o - s.mean) * (o - s.mean).transpose();
    s.covariance /= static_cast<double>(obs.size());
    s.observation_count = static_cast<double>(obs.size());
    return s;
  };
  TopoMap warm;
  warm.feature_names = {"f0", "f1", "f2"};
  warm.feature_units = {"1", "1", "1"};
  const double total = static_cast<double>(merged.size() + outliers.size());
  warm.states = {stateOf(merged, 0, merged.size() / total), stateOf(outliers, 1, outliers.size() / total)};
  ASSERT_EQ(d.setMap(warm), "");
  const FitResult r = d.refit();
  ASSERT_TRUE(r.fitted);
  EXPECT_GE(r.accepted_additions, 1);
  const TopoMap m = d.map();
  // P and Q each own a state (mean within 1 sd, 200 observations each); the outliers keep theirs.
  ASSERT_EQ(m.numStates(), 3);
  for (const Eigen::Vector3d& mu : {p_mu, q_mu}) {
    int hits = 0;
    for (const MapState& s : m.states)
      if ((s.mean - mu).cwiseQuotient(sd).norm() < 1.0 && std::abs(s.observation_count - 200.0) < 5.0) ++hits;
    EXPECT_EQ(hits, 1) << "place at " << mu.transpose();
  }
}

// The search schedule (DynamicEmParams::search_period, novelty_observations).
TEST(DynamicEm, WarmRefitsSearchOnlyOnSchedule) {
  DynamicEmParams p = params2d();
  p.search_period = 3;
  p.search_fraction = 1.0;  // the period alone (150 new of >= 1050 never reach the store size)
  DynamicEm d(p);
  Places pl(21);
  feed(&d, &pl, 900, 3);
  std::vector<bool> searched;
  std::vector<int> steps;
  for (int k = 0; k < 7; ++k) {
    if (k > 0) feed(&d, &pl, 150, 3, 0, 100.0 * k);  // the same three places
    const FitResult r = d.refit();
    ASSERT_TRUE(r.fitted);
    searched.push_back(r.searched);
    steps.push_back(r.outer_steps);
    EXPECT_EQ(r.num_states, 3);
    // Outside all 99.9 % regions: 0.15 of 150 draws of the known places expected.
    if (!r.searched) {
      EXPECT_LE(r.novel_observations, 2);
    }
  }
  // The first fit searches; then every third re-fit.
  EXPECT_EQ(searched, std::vector<bool>({true, false, false, true, false, false, true}));
  for (std::size_t k = 0; k < steps.size(); ++k) {
    if (searched[k]) {
      EXPECT_GE(steps[k], 2) << k;  // warm run + at least one trial
    }
    else EXPECT_EQ(steps[k], 1) << k;              // the warm stabilisation only
  }
  expectThreePlaces(d, pl);

  // search_period 1: the paper's procedure at every re-fit.
  p.search_period = 1;
  DynamicEm every(p);
  Places pl1(21);
  feed(&every, &pl1, 900, 3);
  for (int k = 0; k < 3; ++k) {
    if (k > 0) feed(&every, &pl1, 150, 3, 0, 100.0 * k);
    EXPECT_TRUE(every.refit().searched);
  }
}

TEST(DynamicEm, AYoungStoreIsSearchedMoreOften) {
  // search_fraction 0.25: a search once the observations since the last one are a quarter of
  // the store: 100 of 1000, 200 of 1100 no; 300 of 1200 yes.
  DynamicEmParams p = params2d();
  p.search_period = 1000;
  p.search_fraction = 0.25;
  DynamicEm d(p);
  Places pl(25);
  feed(&d, &pl, 900, 3);
  std::vector<bool> searched{d.refit().searched};
  for (int k = 1; k <= 4; ++k) {
    feed(&d, &pl, 100, 3, 0, 100.0 * k);
    const FitResult r = d.refit();
    EXPECT_LT(r.novel_observations, p.novelty_observations);
    searched.push_back(r.searched);
  }
  EXPECT_EQ(searched, std::vector<bool>({true, false, false, true, false}));
  expectThreePlaces(d, pl);
}

TEST(DynamicEm, NovelObservationsTriggerASearch) {
  for (int novel : {8, 40}) {
    DynamicEmParams p = params2d();
    p.search_period = 1000;  // only novelty can trigger
    p.search_fraction = 1.0;
    DynamicEm d(p);
    Places pl(22);
    feed(&d, &pl, 900, 3);
    ASSERT_TRUE(d.refit().fitted);
    ASSERT_EQ(d.map().numStates(), 3);
    const std::vector<std::uint32_t> ids = d.stateIds();
    // 60 more of the known places (inside their 99.9 % regions), then `novel` of place 3,
    // 10 sd away from every known place in the variance feature.
    feed(&d, &pl, 60, 3, 0, 100.0);
    for (int i = 0; i < novel; ++i) d.addObservation(pl.draw(3), 200.0 + 0.1 * i);
    const FitResult r = d.refit();
    EXPECT_EQ(r.novel_observations, novel);  // exactly place 3's: none of the 60, all of these
    if (novel < p.novelty_observations) {
      EXPECT_FALSE(r.searched);
      EXPECT_EQ(r.outer_steps, 1);
      EXPECT_EQ(r.num_states, 3);
      EXPECT_EQ(d.stateIds(), ids);
    } else {
      EXPECT_TRUE(r.searched);
      EXPECT_EQ(r.num_states, 4);  // the new place found at this re-fit, not 1000 later
      const auto nd = nearest(d.map(), pl.mu[3], pl.sd);
      EXPECT_LT(nd.second, 0.5);
      EXPECT_EQ(r.added_ids.size(), 1u);
      EXPECT_TRUE(r.removed_ids.empty());
    }
  }
}

TEST(DynamicEm, EntropyBelowThresholdTriggersASearch) {
  // A place whose observations leave the store: its state must go at once, not at the next
  // scheduled search.
  DynamicEmParams p = params2d();
  p.search_period = 1000;
  p.search_fraction = 1.0;  // 590 new of 600 stored
  p.store_capacity = 600;
  DynamicEm d(p);
  Places pl(23);
  feed(&d, &pl, 600, 3);  // places 0, 1, 2 in turns of 50
  ASSERT_TRUE(d.refit().fitted);
  ASSERT_EQ(d.map().numStates(), 3);
  // Places 0 and 1 only from now on: 590 of them evict every place-2 observation but 10 or fewer.
  for (int i = 0; i < 590; ++i) d.addObservation(pl.draw((i / 50) % 2), 100.0 + 0.1 * i);
  const FitResult r = d.refit();
  EXPECT_TRUE(r.searched);
  EXPECT_EQ(r.num_states, 2);
  EXPECT_GE(r.entropy_removals, 1);
  EXPECT_EQ(r.removed_ids.size(), 1u);
}

TEST(DynamicEm, SetMapAndSetParamsForceASearch) {
  DynamicEmParams p = params2d();
  p.search_period = 1000;
  DynamicEm d(p);
  Places pl(24);
  feed(&d, &pl, 900, 3);
  ASSERT_TRUE(d.refit().searched);
  feed(&d, &pl, 50, 3, 0, 100.0);
  EXPECT_FALSE(d.refit().searched);
  DynamicEmParams q = p;
  q.entropy_threshold = std::log(10.0);
  ASSERT_EQ(d.setParams(q), "");
  feed(&d, &pl, 50, 3, 0, 200.0);
  EXPECT_TRUE(d.refit().searched);
  feed(&d, &pl, 50, 3, 0, 300.0);
  EXPECT_FALSE(d.refit().searched);
  ASSERT_EQ(d.setMap(d.map()), "");
  feed(&d, &pl, 50, 3, 0, 400.0);
  EXPECT_TRUE(d.refit().searched);
  feed(&d, &pl, 50, 3, 0, 500.0);
  EXPECT_FALSE(d.refit().searched);
  d.requestSearch();  // the offline tool's final map
  EXPECT_TRUE(d.refit().searched);
  EXPECT_FALSE(d.refit().searched);
}

TEST(DynamicEm, SetMapRefusesTheLastId) {
  DynamicEm d(params2d());
  Places pl(26);
  feed(&d, &pl, 300, 3);
  ASSERT_TRUE(d.refit().fitted);
  TopoMap m = d.map();
  m.states.back().id = std::numeric_limits<std::uint32_t>::max();  // the next id would wrap to 0
  EXPECT_EQ(d.setMap(m), "state id 4294967295 leaves no id for the states the mapper adds");
  m.states.back().id = std::numeric_limits<std::uint32_t>::max() - 1;
  EXPECT_EQ(d.setMap(m), "");
}

TEST(DynamicEm, SetParamsRefusesAnotherFeatureCount) {
  DynamicEmParams p = params2d();
  DynamicEm d(p);
  Places pl(25);
  feed(&d, &pl, 300, 3);
  ASSERT_TRUE(d.refit().fitted);
  // One more feature whose bounds begin with the old ones (it compared equal, was taken, and the
  // next refit read the store's rows of 2 as rows of 3), and one fewer.
  for (const Eigen::Index m : {Eigen::Index(3), Eigen::Index(1)}) {
    DynamicEmParams q = p;
    q.feature_lower = Eigen::VectorXd::Zero(m);
    q.feature_upper = Eigen::VectorXd::Constant(m, p.feature_upper[0]);
    q.feature_lower.head(std::min<Eigen::Index>(m, 2)) = p.feature_lower.head(std::min<Eigen::Index>(m, 2));
    q.feature_upper.head(std::min<Eigen::Index>(m, 2)) = p.feature_upper.head(std::min<Eigen::Index>(m, 2));
    EXPECT_EQ(d.setParams(q), "the number of features M cannot change at run time") << m;
    EXPECT_EQ(d.dimension(), 2);
  }
  feed(&d, &pl, 50, 3, 0, 100.0);
  EXPECT_TRUE(d.refit().fitted);
}

// ---- the state count for correlated observations (issue 15, SampleSize) --------------------

namespace {

// A robot dwelling in and moving between 3 places, read at 10 Hz: a scalar reading (a free
// area [m^2]) whose level, noise and a slow drift (the robot moving inside the place) follow
// the place; 1.5 s ramps between places (a door). 6 visits of 30-50 s, ~4 min.
struct Reading {
  double stamp, value;
};

std::vector<Reading> threePlaceReadings(std::uint64_t seed) {
  const double level[3] = {20.0, 45.0, 70.0}, noise[3] = {3.0, 5.0, 7.0};
  const int order[6] = {0, 1, 2, 1, 0, 2};
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> g;
  std::uniform_real_distribution<double> dwell(30.0, 50.0);
  std::vector<Reading> out;
  double t = 0.0;
  auto emit = [&](double lvl, double sd, double drift) {
    out.push_back({t, lvl + drift + sd * g(rng)});
    t += 0.1;
  };
  for (int v = 0; v < 6; ++v) {
    const int p = order[v];
    const double len = dwell(rng), phase = 6.283185307179586 * dwell(rng) / 50.0;
    for (double s = 0.0; s < len; s += 0.1) emit(level[p], noise[p], 2.0 * std::sin(0.3 * s + phase));
    if (v + 1 < 6) {
      const int q = order[v + 1];
      for (double s = 0.0; s < 1.5; s += 0.1) {
        const double a = s / 1.5;
        emit((1 - a) * level[p] + a * level[q], (1 - a) * noise[p] + a * noise[q], 0.0);
      }
    }
  }
  return out;
}

// The observations of those readings: windowed mean and variance over `window` [s] after every
// reading (10 Hz), every `decimate`-th of them kept; fed to DynamicEm with a re-fit every 20 s
// of sensor time, then requestSearch() and the final re-fit (as the offline tool ends).
FitResult mapReadings(const std::vector<Reading>& readings, double window, int decimate, SampleSize rule,
                      double penalty_factor, TopoMap* map = nullptr) {
  DynamicEmParams p;
  p.feature_lower = Eigen::Vector2d(0.0, 0.0);
  p.feature_upper = Eigen::Vector2d(100.0, 2500.0);
  p.sample_size = rule;
  p.penalty_factor = penalty_factor;
  DynamicEm d(p);
  WindowedStatistic::Params wp;
  wp.window = window;
  wp.min_count = 3;
  WindowedStatistic stat(wp);
  double next_refit = 20.0;
  for (std::size_t i = 0; i < readings.size(); ++i) {
    stat.add(readings[i].stamp, readings[i].value);
    if (!stat.ready(readings[i].stamp) || i % static_cast<std::size_t>(decimate) != 0) continue;
    const WindowedStatistic::Moments m = stat.moments(readings[i].stamp);
    d.addObservation(Eigen::Vector2d(m.mean, m.variance), readings[i].stamp);
    if (readings[i].stamp >= next_refit) {
      d.refit();
      next_refit += 20.0;
    }
  }
  d.requestSearch();
  const FitResult r = d.refit();
  if (map) *map = d.map();
  return r;
}

}  // namespace

// The requirement: the same stream at 10 Hz and decimated to 2 Hz, with windows of 1 s
// and 4 s, gives the same number of states. tau follows the rate and the window (about the
// window in observations plus the drift), so t / tau, and with it the comparisons, barely move.
// The states are the 3 places and the door: the windows straddling two places (3-8 % of the
// observations) lie between the places' levels with a high variance and are a cluster of their own at every
// rate and window, as the paper's "entrance, mainly noise" (measured: 4 states in all four
// variants; plain BIC 8 and 24 at 10 Hz, 4 at 2 Hz).
TEST(DynamicEm, EffectiveSampleSizeGivesTheSameStatesAtAnyRateAndWindow) {
  const std::vector<Reading> readings = threePlaceReadings(21);
  int old_rule_wrong = 0;
  for (double window : {1.0, 4.0}) {
    for (int decimate : {1, 5}) {
      TopoMap map;
      const FitResult r = mapReadings(readings, window, decimate, SampleSize::Effective, 1.0, &map);
      ASSERT_TRUE(r.fitted);
      ASSERT_EQ(r.num_states, 4) << "window " << window << " s, " << 10 / decimate << " Hz";
      // The door: its windowed means spread over the levels it joins, a std > 3x any place's
      // (15 against <= 2.5 m^2); the others one per place, at its level.
      std::vector<MapState> st = map.states;
      auto spread = [](const MapState& a) { return std::sqrt(a.covariance(0, 0)); };
      std::sort(st.begin(), st.end(), [&](const MapState& a, const MapState& b) { return spread(a) < spread(b); });
      EXPECT_GT(spread(st[3]), 3.0 * spread(st[2]));
      std::sort(st.begin(), st.begin() + 3, [](const MapState& a, const MapState& b) { return a.mean[0] < b.mean[0]; });
      for (int p = 0; p < 3; ++p) EXPECT_NEAR(st[static_cast<std::size_t>(p)].mean[0], 20.0 + 25.0 * p, 1.5) << p;
      EXPECT_GT(r.autocorrelation_time, 1.0);
      EXPECT_NEAR(r.effective_observations * r.autocorrelation_time, r.report.observations_used, 1e-6);
      EXPECT_DOUBLE_EQ(r.report.autocorrelation_time, r.autocorrelation_time);
      const FitResult old = mapReadings(readings, window, decimate, SampleSize::Independent, 1.0);
      ASSERT_TRUE(old.fitted);
      EXPECT_EQ(old.autocorrelation_time, 1.0);
      if (old.num_states != 4) ++old_rule_wrong;
      std::printf("window %.0f s, %2d Hz: t %zu, tau %.1f, states %d (every observation independent: %d)\n", window,
                  10 / decimate, r.report.observations_used, r.autocorrelation_time, r.num_states, old.num_states);
    }
  }
  // What the test guards against: plain BIC (penalty 1) over-splits this stream.
  EXPECT_GE(old_rule_wrong, 1);
}
