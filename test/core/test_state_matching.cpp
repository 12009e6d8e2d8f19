// State matching (state_matching.h): ids that follow the stored observations, and lineage.
// Hand-made responsibility matrices first, then DynamicEm re-fits that permute, split and merge.
#include "topo_em/core/state_matching.h"
#include "topo_em/core/dynamic_em.h"

#include <algorithm>
#include <random>

#include <gtest/gtest.h>

#include "places_stream.h"

using namespace topo_em::core;

namespace {

// T x N responsibilities with row i all on column cols[i].
Eigen::MatrixXd hard(const std::vector<int>& cols, int n) {
  Eigen::MatrixXd w = Eigen::MatrixXd::Zero(static_cast<Eigen::Index>(cols.size()), n);
  for (std::size_t i = 0; i < cols.size(); ++i) w(static_cast<Eigen::Index>(i), cols[i]) = 1.0;
  return w;
}

std::vector<int> repeat(std::initializer_list<std::pair<int, int>> runs) {  // {column, count}...
  std::vector<int> out;
  for (const auto& r : runs) out.insert(out.end(), static_cast<std::size_t>(r.second), r.first);
  return out;
}

bool hasEntry(const StateMatch& m, std::uint32_t from, std::uint32_t to, double fraction) {
  for (const LineageEntry& e : m.lineage)
    if (e.old_id == from && e.new_id == to) return std::abs(e.fraction - fraction) < 1e-12;
  return false;
}

}  // namespace

TEST(StateMatching, CoAssignmentIsTheSoftCountOfSharedObservations) {
  Eigen::MatrixXd w_old(3, 2), w_new(3, 2);
  w_old << 1.0, 0.0, 0.5, 0.5, 0.0, 1.0;
  w_new << 0.8, 0.2, 0.0, 1.0, 0.0, 1.0;
  const Eigen::MatrixXd c = coAssignment(w_old, w_new);
  // C(0,0) = 1*0.8 + 0.5*0 + 0*0; C(0,1) = 1*0.2 + 0.5*1; C(1,0) = 0; C(1,1) = 0.5 + 1.
  EXPECT_DOUBLE_EQ(c(0, 0), 0.8);
  EXPECT_DOUBLE_EQ(c(0, 1), 0.7);
  EXPECT_DOUBLE_EQ(c(1, 0), 0.0);
  EXPECT_DOUBLE_EQ(c(1, 1), 1.5);
  EXPECT_EQ(coAssignment(w_old, Eigen::MatrixXd(2, 2)).sum(), 0.0);  // rows disagree: nothing shared
}

TEST(StateMatching, PermutedStatesKeepTheirIds) {
  // Old: ids 7 (rows 0-3), 9 (rows 4-9). The re-fit put them in the other order, softly.
  const Eigen::MatrixXd w_old = hard(repeat({{0, 4}, {1, 6}}), 2);
  Eigen::MatrixXd w_new(10, 2);
  for (int i = 0; i < 10; ++i) w_new.row(i) = i < 4 ? Eigen::RowVector2d(0.1, 0.9) : Eigen::RowVector2d(0.8, 0.2);
  std::uint32_t next = 12;
  const StateMatch m = matchStates(w_old, {7, 9}, w_new, 0.1, &next);
  EXPECT_EQ(m.ids, (std::vector<std::uint32_t>{9, 7}));
  EXPECT_TRUE(m.added_ids.empty());
  EXPECT_TRUE(m.removed_ids.empty());
  EXPECT_TRUE(m.lineage.empty());
  EXPECT_EQ(next, 12u);
}

TEST(StateMatching, AnEvenSplitGivesTwoNewIdsAndLineageToBoth) {
  const Eigen::MatrixXd w_old = hard(repeat({{0, 10}}), 1);
  const Eigen::MatrixXd w_new = hard(repeat({{0, 5}, {1, 5}}), 2);
  std::uint32_t next = 5;
  const StateMatch m = matchStates(w_old, {4}, w_new, 0.1, &next);
  EXPECT_EQ(m.ids, (std::vector<std::uint32_t>{5, 6}));
  EXPECT_EQ(m.removed_ids, (std::vector<std::uint32_t>{4}));
  EXPECT_EQ(m.added_ids, (std::vector<std::uint32_t>{5, 6}));
  ASSERT_EQ(m.lineage.size(), 2u);
  EXPECT_TRUE(hasEntry(m, 4, 5, 0.5));
  EXPECT_TRUE(hasEntry(m, 4, 6, 0.5));
  EXPECT_EQ(next, 7u);
}

TEST(StateMatching, AnUnevenSplitKeepsTheIdOnTheMajority) {
  const Eigen::MatrixXd w_old = hard(repeat({{0, 10}}), 1);
  const Eigen::MatrixXd w_new = hard(repeat({{1, 3}, {0, 7}}), 2);
  std::uint32_t next = 5;
  const StateMatch m = matchStates(w_old, {4}, w_new, 0.1, &next);
  EXPECT_EQ(m.ids, (std::vector<std::uint32_t>{4, 5}));
  EXPECT_TRUE(m.removed_ids.empty());
  EXPECT_EQ(m.added_ids, (std::vector<std::uint32_t>{5}));
  ASSERT_EQ(m.lineage.size(), 1u);  // 4 -> 4 is not listed
  EXPECT_TRUE(hasEntry(m, 4, 5, 0.3));
}

TEST(StateMatching, AMergeKeepsTheLargerIdAndListsTheOther) {
  // Old: id 1 on 6 rows, id 2 on 4 rows; the re-fit explains all 10 by one state.
  const Eigen::MatrixXd w_old = hard(repeat({{0, 6}, {1, 4}}), 2);
  const Eigen::MatrixXd w_new = Eigen::MatrixXd::Ones(10, 1);
  std::uint32_t next = 3;
  const StateMatch m = matchStates(w_old, {1, 2}, w_new, 0.1, &next);
  EXPECT_EQ(m.ids, (std::vector<std::uint32_t>{1}));
  EXPECT_EQ(m.removed_ids, (std::vector<std::uint32_t>{2}));
  EXPECT_TRUE(m.added_ids.empty());
  ASSERT_EQ(m.lineage.size(), 1u);
  EXPECT_TRUE(hasEntry(m, 2, 1, 1.0));
  EXPECT_EQ(next, 3u);
}

TEST(StateMatching, TwoOldIntoOneNewWhenNeitherSurvivesAlone) {
  // Old ids 1, 2 (5 rows each) and 3 (5 rows); new: state A takes all of 1 and 2, B all of 3,
  // but 1 and 2 tie on A: the first by index keeps its id (strictly larger mass needed).
  const Eigen::MatrixXd w_old = hard(repeat({{0, 5}, {1, 5}, {2, 5}}), 3);
  const Eigen::MatrixXd w_new = hard(repeat({{0, 10}, {1, 5}}), 2);
  std::uint32_t next = 4;
  const StateMatch m = matchStates(w_old, {1, 2, 3}, w_new, 0.1, &next);
  EXPECT_EQ(m.ids, (std::vector<std::uint32_t>{1, 3}));
  EXPECT_EQ(m.removed_ids, (std::vector<std::uint32_t>{2}));
  EXPECT_TRUE(hasEntry(m, 2, 1, 1.0));
}

TEST(StateMatching, AStateWithoutObservationsDisappearsWithoutLineage) {
  // Old id 8 explains none of the shared rows (its observations left the store).
  Eigen::MatrixXd w_old = hard(repeat({{0, 10}}), 2);
  w_old.col(1).setConstant(0.05);  // 0.5 observations in all: less than one
  w_old.col(0).setConstant(0.95);
  const Eigen::MatrixXd w_new = Eigen::MatrixXd::Ones(10, 1);
  std::uint32_t next = 9;
  const StateMatch m = matchStates(w_old, {3, 8}, w_new, 0.1, &next);
  EXPECT_EQ(m.ids, (std::vector<std::uint32_t>{3}));
  EXPECT_EQ(m.removed_ids, (std::vector<std::uint32_t>{8}));
  EXPECT_TRUE(m.lineage.empty());
}

TEST(StateMatching, SmallSharesAreLeftOutButARemovedStateListsItsLargest) {
  // Old id 0 (10 rows) spreads 5 % each over new states 0..19: removed, one entry (the first
  // largest); old id 1 (10 rows) is kept by new state 20 and gives 15 % to the added ids[0].
  const int n_new = 21;
  Eigen::MatrixXd w_old = Eigen::MatrixXd::Zero(20, 2);
  w_old.topRows(10).col(0).setOnes();
  w_old.bottomRows(10).col(1).setOnes();
  Eigen::MatrixXd w_new = Eigen::MatrixXd::Zero(20, n_new);
  w_new.topRows(10).leftCols(20).setConstant(0.05);
  w_new.bottomRows(10).col(20).setConstant(0.85);
  w_new.bottomRows(10).col(0).setConstant(0.15);
  std::uint32_t next = 2;
  const StateMatch m = matchStates(w_old, {0, 1}, w_new, 0.1, &next);
  EXPECT_EQ(m.ids[20], 1u);
  ASSERT_EQ(m.lineage.size(), 2u);
  EXPECT_EQ(m.lineage[0].old_id, 0u);
  EXPECT_EQ(m.lineage[0].new_id, m.ids[0]);
  EXPECT_NEAR(m.lineage[0].fraction, 0.05, 1e-12);
  EXPECT_EQ(m.lineage[1].old_id, 1u);  // 15 % of id 1 went to the added state ids[0]
  EXPECT_EQ(m.lineage[1].new_id, m.ids[0]);
  EXPECT_NEAR(m.lineage[1].fraction, 0.15, 1e-12);
}

TEST(StateMatching, NoPreviousStatesGivesFreshIds) {
  std::uint32_t next = 0;
  const StateMatch m = matchStates(Eigen::MatrixXd(), {}, Eigen::MatrixXd::Constant(4, 2, 0.5), 0.1, &next);
  EXPECT_EQ(m.ids, (std::vector<std::uint32_t>{0, 1}));
  EXPECT_TRUE(m.lineage.empty());
  EXPECT_TRUE(m.removed_ids.empty());
}

// --- through DynamicEm

namespace {

// The places stream of test_dynamic_em (places_stream.h); these tests visit the first three.
using topo_em::test::params2d;
using topo_em::test::Places;

void feed(DynamicEm* d, Places* pl, int t, const std::vector<int>& places, double t0 = 0.0) {
  for (int i = 0; i < t; ++i) d->addObservation(pl->draw(places[static_cast<std::size_t>(i / 50) % places.size()]), t0 + 0.1 * i);
}

int nearestState(const TopoMap& m, const Eigen::Vector2d& mu, const Eigen::Vector2d& sd) {
  return topo_em::test::nearest(m, mu, sd).first;
}

}  // namespace

TEST(StateMatching, RefitOfAReorderedBroadenedMapKeepsItsIds) {
  DynamicEm fit(params2d());
  Places pl(3);
  feed(&fit, &pl, 900, {0, 1, 2});
  ASSERT_TRUE(fit.refit().fitted);
  const TopoMap good = fit.map();
  ASSERT_EQ(good.numStates(), 3);
  // The same states, in reverse order, ids 40..42, standard deviations 5x: EM re-fits them to
  // the tight places. The Gaussians before and after overlap by a Bhattacharyya coefficient of
  // 5/13 = 0.38 (2 features), which the former rule (>= 0.5) did not match.
  TopoMap loaded = good;
  std::reverse(loaded.states.begin(), loaded.states.end());
  for (std::size_t k = 0; k < loaded.states.size(); ++k) {
    loaded.states[k].id = static_cast<std::uint32_t>(40 + k);
    loaded.states[k].covariance *= 25.0;
  }
  loaded.transitions.resize(0, 0);
  DynamicEmParams p = params2d();
  p.search_period = 1000;
  DynamicEm d(p);
  Places same(3);
  feed(&d, &same, 900, {0, 1, 2});
  ASSERT_EQ(d.setMap(loaded), "");
  const FitResult r = d.refit();
  ASSERT_TRUE(r.fitted);
  const TopoMap m = d.map();
  ASSERT_EQ(m.numStates(), 3);
  EXPECT_TRUE(r.added_ids.empty());
  EXPECT_TRUE(r.removed_ids.empty());
  EXPECT_TRUE(m.lineage.empty());
  for (int place = 0; place < 3; ++place) {
    const int before = nearestState(loaded, pl.mu[static_cast<std::size_t>(place)], pl.sd);
    const int after = nearestState(m, pl.mu[static_cast<std::size_t>(place)], pl.sd);
    EXPECT_EQ(loaded.states[static_cast<std::size_t>(before)].id, m.states[static_cast<std::size_t>(after)].id)
        << "place " << place;
  }
}

TEST(StateMatching, RefitSplitGivesLineageFromTheOldState) {
  // Two places under max_states 1: one state; max_states 3 then lets the re-fit split it.
  DynamicEmParams p = params2d();
  p.max_states = 1;
  DynamicEm d(p);
  Places pl(5);
  feed(&d, &pl, 600, {0, 1});
  ASSERT_TRUE(d.refit().fitted);
  ASSERT_EQ(d.map().numStates(), 1);
  const std::uint32_t old_id = d.map().states[0].id;
  p.max_states = 3;
  ASSERT_EQ(d.setParams(p), "");
  const FitResult r = d.refit();
  ASSERT_TRUE(r.fitted);
  const TopoMap m = d.map();
  ASSERT_EQ(m.numStates(), 2);
  EXPECT_EQ(m.validate(), "");
  // The halves are 300 / 300 observations: each takes about half of the old state's.
  int listed = 0;
  for (const MapState& s : m.states) {
    if (s.id == old_id) continue;
    for (const LineageEntry& e : m.lineage)
      if (e.old_id == old_id && e.new_id == s.id) {
        EXPECT_NEAR(e.fraction, 0.5, 0.05);
        ++listed;
      }
  }
  EXPECT_EQ(listed, m.indexOf(old_id) < 0 ? 2 : 1);
}

TEST(StateMatching, RefitMergeGivesLineageIntoTheSurvivor) {
  // A loaded map that splits one place into two halves; the searched re-fit merges them back.
  DynamicEm fit(params2d());
  Places pl(9);
  feed(&fit, &pl, 600, {0});
  ASSERT_TRUE(fit.refit().fitted);
  TopoMap halves = fit.map();
  ASSERT_EQ(halves.numStates(), 1);
  MapState a = halves.states[0], b = halves.states[0];
  a.id = 20;
  b.id = 21;
  a.mean[0] -= 0.5 * pl.sd[0];
  b.mean[0] += 0.5 * pl.sd[0];
  a.weight = b.weight = 0.5;
  halves.states = {a, b};
  halves.transitions.resize(0, 0);
  DynamicEm d(params2d());
  Places same(9);
  feed(&d, &same, 600, {0});
  ASSERT_EQ(d.setMap(halves), "");
  const FitResult r = d.refit();
  ASSERT_TRUE(r.fitted);
  const TopoMap m = d.map();
  ASSERT_EQ(m.numStates(), 1);
  const std::uint32_t survivor = m.states[0].id;
  ASSERT_TRUE(survivor == 20u || survivor == 21u);
  const std::uint32_t gone = survivor == 20u ? 21u : 20u;
  EXPECT_EQ(r.removed_ids, (std::vector<std::uint32_t>{gone}));
  ASSERT_EQ(m.lineage.size(), 1u);
  EXPECT_EQ(m.lineage[0].old_id, gone);
  EXPECT_EQ(m.lineage[0].new_id, survivor);
  EXPECT_GT(m.lineage[0].fraction, 0.99);
}
