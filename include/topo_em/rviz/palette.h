// Colours of topological states in the rviz displays: colour-blind-safe palettes and a registry
// that gives each state one colour for its whole life. No Qt, no ROS: unit-tested on its own.
#pragma once

#include <cstddef>
#include <cstdint>
#include <map>
#include <string>
#include <vector>

namespace topo_em {
namespace rviz_plugins {

// A colour, each channel in [0, 1].
struct Rgb {
  float r = 0.0f;
  float g = 0.0f;
  float b = 0.0f;
};

// Builds an Rgb from 0xRRGGBB.
Rgb rgbFromHex(std::uint32_t hex);
// "#RRGGBB", channels rounded to the nearest of 0..255.
std::string toHex(const Rgb& c);

// The palettes a user can choose. Every set is colour-blind safe as a set; black and greys are
// left out (black vanishes on rviz's dark background, grey means "removed state").
enum class PaletteId : int {
  kExtended = 0,  // Okabe-Ito (7) then Paul Tol "muted" (9): 16 colours
  kOkabeIto = 1,  // Okabe & Ito (2002), without black: 7 colours
  kTolBright = 2, // Paul Tol "bright", without grey: 6 colours
  kTolMuted = 3,  // Paul Tol "muted", without pale grey: 9 colours
};

class Palette {
 public:
  explicit Palette(PaletteId id = PaletteId::kExtended);

  PaletteId id() const { return id_; }
  std::size_t size() const { return colors_.size(); }
  // Colour of palette slot `slot`, wrapping around: slot and slot + size() share a colour.
  Rgb color(std::size_t slot) const;
  // Human name of the palette, e.g. for an rviz enum property.
  static std::string name(PaletteId id);
  static std::vector<PaletteId> all();

  // The colour of a state that is no longer in the map (or was never seen in one): Tol's grey.
  static Rgb removedColor();

 private:
  PaletteId id_;
  std::vector<Rgb> colors_;
};

// Darkens `c` with the belief of the state it stands for, so uncertain points fade towards black:
// c * (kMinShade + (1 - kMinShade) * p), p clamped to [0, 1]; a NaN belief counts as 0.
constexpr float kMinShade = 0.3f;
Rgb shadeByBelief(const Rgb& c, double probability);

// One line of a TopoMap's lineage (TopoMap.msg, LineageEntry.msg): share `fraction` [1] of
// the observations of old_id is explained by new_id after the re-fit.
struct IdLineage {
  std::uint32_t old_id = 0;
  std::uint32_t new_id = 0;
  double fraction = 0.0;
};

enum class StateLife {
  kUnknown,  // never listed in a map version applied here
  kLive,     // in the newest map version applied here
  kRemoved,  // listed once, not in the newest map version
};

// Gives each state id a palette slot that it keeps while it lives in the map. A new state takes
// the lowest slot no live state holds, so with at most palette-size live states no two share a
// colour (id mod size would let ids 0 and 16 collide). Slots are palette-independent: the same
// registry serves displays with different palettes.
//
// Map versions may arrive out of order (States wait for tf in a message filter while the newer
// TopoMap is already in): only the newest version (by map stamp) decides which states are live;
// an older one can only add ids that are already gone, as removed.
//
// Lineage (from TopoMap messages) makes history read in today's states: a removed id is drawn
// in the colour of its successor, the state that took the largest share of its observations,
// followed through every later re-fit (successor of the successor ...) to a live state. Only an
// id whose chain ends in no live state (its place disappeared) is grey. A new id that is the
// successor of an id removed in the same version takes over that id's slot, so a place whose
// state got a new id keeps its colour.
class StateColorRegistry {
 public:
  // Applies the state set of the map version stamped `map_stamp` [s] (TopoMap.header.stamp, or
  // State.map_stamp) and, from a TopoMap, its lineage. Returns true when a colour may have
  // changed (a slot assigned, freed or handed over, a successor learnt).
  bool applyMap(double map_stamp, const std::vector<std::uint32_t>& state_ids,
                const std::vector<IdLineage>& lineage = {});
  // The live state `id` stands for now: id itself when live, else its successor's (followed
  // to a live id), else id (a place that disappeared, or one never seen in a map).
  std::uint32_t resolve(std::uint32_t id) const;
  // Forgets everything when the clock `now` [s] moved back (a rosbag loop, a restarted
  // simulation: the same ids will be reused by a new history). Returns true if it cleared.
  bool noteClock(double now);
  void clear();

  StateLife life(std::uint32_t id) const;
  // Palette slot of a live state; -1 for any other.
  int slot(std::uint32_t id) const;
  // The colour of resolve(id) in `palette`; Palette::removedColor() unless that state is live.
  Rgb color(std::uint32_t id, const Palette& palette) const;
  std::size_t liveCount() const { return slots_.size(); }
  // Changes whenever applyMap/noteClock/clear changed a colour: displays re-colour on change.
  std::uint64_t version() const { return version_; }

 private:
  std::map<std::uint32_t, int> slots_;  // live id -> slot
  std::map<std::uint32_t, bool> known_; // every id seen -> still live
  // removed id -> (successor, share): the largest share its lineage gave
  std::map<std::uint32_t, std::pair<std::uint32_t, double>> successor_;
  std::map<std::uint32_t, int> freed_slot_;  // id removed by the newest version -> its slot
  std::map<std::uint32_t, bool> fresh_;      // ids slotted by the newest version -> may take a freed slot
  bool have_map_ = false;
  double newest_map_stamp_ = 0.0;  // [s]
  bool have_clock_ = false;
  double last_clock_ = 0.0;  // [s]
  std::uint64_t version_ = 0;
};

}  // namespace rviz_plugins
}  // namespace topo_em
