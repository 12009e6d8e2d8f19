#include <cmath>
#include <limits>
#include <set>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "topo_em/rviz/palette.h"

namespace topo_em {
namespace rviz_plugins {
namespace {

void expectRgb(const Rgb& c, int r, int g, int b) {
  EXPECT_FLOAT_EQ(c.r, r / 255.0f);
  EXPECT_FLOAT_EQ(c.g, g / 255.0f);
  EXPECT_FLOAT_EQ(c.b, b / 255.0f);
}

TEST(Palette, HexRoundTrip) {
  expectRgb(rgbFromHex(0xE69F00), 230, 159, 0);
  EXPECT_EQ(toHex(rgbFromHex(0xE69F00)), "#E69F00");
  EXPECT_EQ(toHex(rgbFromHex(0x0072B2)), "#0072B2");
  Rgb out_of_range;
  out_of_range.r = 2.0f;
  out_of_range.g = -1.0f;
  out_of_range.b = std::numeric_limits<float>::quiet_NaN();
  EXPECT_EQ(toHex(out_of_range), "#FF0000");
}

TEST(Palette, OkabeItoValuesWithoutBlack) {
  // The published values (Okabe & Ito 2002); test/rviz/check_screenshot.py looks for the first four.
  const Palette p(PaletteId::kOkabeIto);
  ASSERT_EQ(p.size(), 7u);
  const char* expected[] = {"#E69F00", "#56B4E9", "#009E73", "#F0E442", "#0072B2", "#D55E00", "#CC79A7"};
  for (std::size_t k = 0; k < 7; ++k) EXPECT_EQ(toHex(p.color(k)), expected[k]) << "slot " << k;
}

TEST(Palette, ExtendedIsOkabeItoThenTolMuted) {
  const Palette ext(PaletteId::kExtended);
  const Palette oi(PaletteId::kOkabeIto);
  const Palette muted(PaletteId::kTolMuted);
  ASSERT_EQ(ext.size(), 16u);
  for (std::size_t k = 0; k < 7; ++k) EXPECT_EQ(toHex(ext.color(k)), toHex(oi.color(k)));
  for (std::size_t k = 0; k < 9; ++k) EXPECT_EQ(toHex(ext.color(7 + k)), toHex(muted.color(k)));
  EXPECT_EQ(toHex(ext.color(7)), "#CC6677");
  EXPECT_EQ(toHex(ext.color(15)), "#AA4499");
}

TEST(Palette, SizesWrapAndDistinct) {
  const std::size_t sizes[] = {16, 7, 6, 9};
  std::size_t k = 0;
  for (PaletteId id : Palette::all()) {
    const Palette p(id);
    EXPECT_EQ(p.size(), sizes[k++]) << Palette::name(id);
    std::set<std::string> seen;
    for (std::size_t s = 0; s < p.size(); ++s) {
      const std::string hex = toHex(p.color(s));
      EXPECT_TRUE(seen.insert(hex).second) << Palette::name(id) << " repeats " << hex;
      EXPECT_NE(hex, toHex(Palette::removedColor())) << "grey is reserved for removed states";
      EXPECT_NE(hex, "#000000");
      EXPECT_EQ(toHex(p.color(s + p.size())), hex) << "slots wrap around";
    }
  }
  EXPECT_EQ(toHex(Palette::removedColor()), "#BBBBBB");
}

TEST(Palette, UnknownIdFallsBackToExtended) {
  const Palette p(static_cast<PaletteId>(42));
  EXPECT_EQ(p.id(), PaletteId::kExtended);
  EXPECT_EQ(p.size(), 16u);
}

TEST(Palette, ShadeByBelief) {
  const Rgb c = rgbFromHex(0xC8641E);  // (200, 100, 30)
  const Rgb full = shadeByBelief(c, 1.0);
  EXPECT_FLOAT_EQ(full.r, c.r);
  EXPECT_FLOAT_EQ(full.b, c.b);
  const Rgb none = shadeByBelief(c, 0.0);
  EXPECT_FLOAT_EQ(none.r, 0.3f * 200.0f / 255.0f);
  EXPECT_FLOAT_EQ(none.g, 0.3f * 100.0f / 255.0f);
  const Rgb half = shadeByBelief(c, 0.5);  // factor 0.3 + 0.7 * 0.5 = 0.65
  EXPECT_NEAR(half.r, 0.65f * 200.0f / 255.0f, 1e-6);
  EXPECT_NEAR(half.b, 0.65f * 30.0f / 255.0f, 1e-6);
  // Bad beliefs: clamped, NaN as 0; the result is always finite.
  EXPECT_FLOAT_EQ(shadeByBelief(c, 7.0).g, c.g);
  EXPECT_FLOAT_EQ(shadeByBelief(c, -1.0).g, none.g);
  EXPECT_FLOAT_EQ(shadeByBelief(c, std::numeric_limits<double>::quiet_NaN()).g, none.g);
}

TEST(StateColorRegistry, NewStatesTakeLowestFreeSlotInIdOrder) {
  StateColorRegistry reg;
  EXPECT_EQ(reg.life(3), StateLife::kUnknown);
  EXPECT_EQ(reg.slot(3), -1);
  const auto v0 = reg.version();
  EXPECT_TRUE(reg.applyMap(1.0, {3, 1, 2}));
  EXPECT_GT(reg.version(), v0);
  EXPECT_EQ(reg.slot(1), 0);
  EXPECT_EQ(reg.slot(2), 1);
  EXPECT_EQ(reg.slot(3), 2);
  EXPECT_EQ(reg.liveCount(), 3u);
  const Palette p(PaletteId::kOkabeIto);
  EXPECT_EQ(toHex(reg.color(2, p)), "#56B4E9");

  // The same version again changes nothing.
  const auto v1 = reg.version();
  EXPECT_FALSE(reg.applyMap(1.0, {1, 2, 3}));
  EXPECT_EQ(reg.version(), v1);
}

TEST(StateColorRegistry, RemovedStateGreyAndItsSlotReused) {
  StateColorRegistry reg;
  const Palette p(PaletteId::kOkabeIto);
  reg.applyMap(1.0, {1, 2, 3});
  EXPECT_TRUE(reg.applyMap(2.0, {1, 3, 7}));
  EXPECT_EQ(reg.life(2), StateLife::kRemoved);
  EXPECT_EQ(reg.slot(2), -1);
  EXPECT_EQ(toHex(reg.color(2, p)), "#BBBBBB");
  // Survivors keep their colours; the newcomer takes the freed slot 1.
  EXPECT_EQ(reg.slot(1), 0);
  EXPECT_EQ(reg.slot(3), 2);
  EXPECT_EQ(reg.slot(7), 1);
  EXPECT_EQ(reg.life(7), StateLife::kLive);
  // Never seen: grey too.
  EXPECT_EQ(toHex(reg.color(99, p)), "#BBBBBB");
}

TEST(StateColorRegistry, OlderMapVersionCannotReviveOrRemove) {
  StateColorRegistry reg;
  reg.applyMap(1.0, {1, 2, 3});
  reg.applyMap(2.0, {1, 3, 7});
  const auto v = reg.version();
  // A State that waited for tf still refers to the map of stamp 1.5.
  EXPECT_FALSE(reg.applyMap(1.5, {1, 2, 3, 5}));
  EXPECT_EQ(reg.version(), v);
  EXPECT_EQ(reg.life(2), StateLife::kRemoved);
  EXPECT_EQ(reg.life(5), StateLife::kRemoved);  // existed then, gone in the newest version
  EXPECT_EQ(reg.life(7), StateLife::kLive);     // absent from the old version, still live
  EXPECT_EQ(reg.slot(7), 1);
}

TEST(StateColorRegistry, NewerMapListingARemovedIdMakesItLiveAgain) {
  // Ids are never reused by one mapper, but a restarted mapper (wall clock, no jump) starts at 0.
  StateColorRegistry reg;
  reg.applyMap(1.0, {0, 1});
  reg.applyMap(2.0, {1});
  EXPECT_EQ(reg.life(0), StateLife::kRemoved);
  EXPECT_TRUE(reg.applyMap(3.0, {0, 1}));
  EXPECT_EQ(reg.life(0), StateLife::kLive);
  EXPECT_EQ(reg.slot(0), 0);
  EXPECT_EQ(reg.slot(1), 1);
}

TEST(StateColorRegistry, IdsCongruentModPaletteSizeStillDistinct) {
  StateColorRegistry reg;
  const Palette p(PaletteId::kExtended);
  std::vector<std::uint32_t> ids;
  for (std::uint32_t k = 0; k < 16; ++k) ids.push_back(16 * k);  // all 0 mod 16
  reg.applyMap(1.0, ids);
  std::set<std::string> colors;
  for (std::uint32_t id : ids) colors.insert(toHex(reg.color(id, p)));
  EXPECT_EQ(colors.size(), 16u);
}

TEST(StateColorRegistry, DuplicateIdsCountOnce) {
  StateColorRegistry reg;
  reg.applyMap(1.0, {4, 4, 9});
  EXPECT_EQ(reg.liveCount(), 2u);
  EXPECT_EQ(reg.slot(4), 0);
  EXPECT_EQ(reg.slot(9), 1);
}

TEST(StateColorRegistry, ClockJumpBackClears) {
  StateColorRegistry reg;
  EXPECT_FALSE(reg.noteClock(10.0));
  reg.applyMap(9.0, {0, 1});
  EXPECT_FALSE(reg.noteClock(11.0));
  EXPECT_FALSE(reg.noteClock(11.0));
  EXPECT_EQ(reg.life(0), StateLife::kLive);
  const auto v = reg.version();
  EXPECT_TRUE(reg.noteClock(2.0));  // rosbag loop
  EXPECT_GT(reg.version(), v);
  EXPECT_EQ(reg.life(0), StateLife::kUnknown);
  EXPECT_EQ(reg.liveCount(), 0u);
  // The replayed history is accepted again, even with older map stamps than before.
  EXPECT_TRUE(reg.applyMap(1.0, {1}));
  EXPECT_EQ(reg.slot(1), 0);
  EXPECT_FALSE(reg.noteClock(std::numeric_limits<double>::quiet_NaN()));
  EXPECT_FALSE(reg.noteClock(3.0));
}

TEST(StateColorRegistry, LineageColoursARemovedIdAsItsSuccessor) {
  StateColorRegistry reg;
  const Palette p(PaletteId::kOkabeIto);
  reg.applyMap(1.0, {0, 1, 2});
  // Re-fit: 0 merged into 1 (all of it); 2 split 60/40 into 5 and 6, both new.
  EXPECT_TRUE(reg.applyMap(2.0, {1, 5, 6}, {{0, 1, 1.0}, {2, 5, 0.6}, {2, 6, 0.4}}));
  EXPECT_EQ(reg.life(0), StateLife::kRemoved);
  EXPECT_EQ(reg.resolve(0), 1u);
  EXPECT_EQ(reg.resolve(2), 5u);
  EXPECT_EQ(toHex(reg.color(0, p)), toHex(reg.color(1, p)));
  // 5 took over 2's slot (the place kept its colour); 6 took the lowest other free slot, 0's.
  EXPECT_EQ(reg.slot(5), 2);
  EXPECT_EQ(reg.slot(6), 0);
  EXPECT_EQ(toHex(reg.color(2, p)), "#009E73");
  // A later re-fit removes 5 into 6: 2's history follows the chain 2 -> 5 -> 6.
  reg.applyMap(3.0, {1, 6}, {{5, 6, 0.9}});
  EXPECT_EQ(reg.resolve(2), 6u);
  EXPECT_EQ(toHex(reg.color(2, p)), toHex(reg.color(6, p)));
  // A place whose observations left the store has no lineage: grey.
  reg.applyMap(4.0, {6});
  EXPECT_EQ(reg.resolve(1), 1u);
  EXPECT_EQ(reg.resolve(0), 0u);
  EXPECT_EQ(toHex(reg.color(0, p)), "#BBBBBB");
  EXPECT_EQ(toHex(reg.color(1, p)), "#BBBBBB");
}

TEST(StateColorRegistry, LineageAfterTheStatesOfItsVersionStillHandsTheSlotOver) {
  // The localizer's States of a new map version may reach the display before the TopoMap.
  StateColorRegistry reg;
  reg.applyMap(1.0, {0, 1, 2});
  reg.applyMap(2.0, {0, 2, 3});  // from a State: no lineage; 3 took slot 1 as lowest free
  EXPECT_EQ(reg.slot(3), 1);
  reg.applyMap(1.0, {0, 1, 2});  // an older State: nothing changes
  EXPECT_EQ(reg.slot(3), 1);
  // Now the TopoMap: 1 -> 3. 3 keeps the slot it has (it is 1's, by chance) and 1 resolves to 3.
  EXPECT_TRUE(reg.applyMap(2.0, {0, 2, 3}, {{1, 3, 0.8}}));
  EXPECT_EQ(reg.resolve(1), 3u);
  EXPECT_EQ(reg.slot(3), 1);
  // With other slots: 2 and 3 removed, 7 (new, slot 1 as lowest free) is 2's successor.
  reg.applyMap(3.0, {0, 7});
  EXPECT_EQ(reg.slot(7), 1);
  reg.applyMap(3.0, {0, 7}, {{2, 7, 0.7}, {3, 7, 0.2}});
  EXPECT_EQ(reg.slot(7), 2);  // 2's slot
  EXPECT_EQ(reg.resolve(3), 7u);
}

TEST(StateColorRegistry, LineageToAStateNotInTheMapIsIgnored) {
  StateColorRegistry reg;
  reg.applyMap(1.0, {0, 1});
  reg.applyMap(2.0, {1}, {{0, 9, 1.0}, {0, 0, 1.0}});
  EXPECT_EQ(reg.resolve(0), 0u);
  EXPECT_EQ(reg.life(0), StateLife::kRemoved);
}

TEST(StateColorRegistry, NaNMapStampIgnored) {
  StateColorRegistry reg;
  EXPECT_FALSE(reg.applyMap(std::numeric_limits<double>::quiet_NaN(), {1}));
  EXPECT_EQ(reg.life(1), StateLife::kUnknown);
}

}  // namespace
}  // namespace rviz_plugins
}  // namespace topo_em
