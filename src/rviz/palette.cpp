#include "topo_em/rviz/palette.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <set>

namespace topo_em {
namespace rviz_plugins {
namespace {

// Okabe & Ito, "Color Universal Design" (2002), in their order, black left out.
const std::uint32_t kOkabeIto[] = {0xE69F00, 0x56B4E9, 0x009E73, 0xF0E442, 0x0072B2, 0xD55E00, 0xCC79A7};
// Paul Tol, "Colour schemes" (SRON/EPS/TN/09-002): the qualitative "bright" and "muted" sets.
const std::uint32_t kTolBright[] = {0x4477AA, 0xEE6677, 0x228833, 0xCCBB44, 0x66CCEE, 0xAA3377};
const std::uint32_t kTolMuted[] = {0xCC6677, 0x332288, 0xDDCC77, 0x117733, 0x88CCEE,
                                   0x882255, 0x44AA99, 0x999933, 0xAA4499};
const std::uint32_t kTolGrey = 0xBBBBBB;

template <std::size_t N>
void append(const std::uint32_t (&hex)[N], std::vector<Rgb>* out) {
  for (std::uint32_t h : hex) out->push_back(rgbFromHex(h));
}

float clamp01(float v) { return std::min(1.0f, std::max(0.0f, v)); }

}  // namespace

Rgb rgbFromHex(std::uint32_t hex) {
  Rgb c;
  c.r = static_cast<float>((hex >> 16) & 0xFF) / 255.0f;
  c.g = static_cast<float>((hex >> 8) & 0xFF) / 255.0f;
  c.b = static_cast<float>(hex & 0xFF) / 255.0f;
  return c;
}

std::string toHex(const Rgb& c) {
  auto byte = [](float v) { return static_cast<int>(std::lround(clamp01(std::isnan(v) ? 0.0f : v) * 255.0f)); };
  char text[8];
  std::snprintf(text, sizeof(text), "#%02X%02X%02X", byte(c.r), byte(c.g), byte(c.b));
  return text;
}

Palette::Palette(PaletteId id) : id_(id) {
  switch (id) {
    case PaletteId::kOkabeIto:
      append(kOkabeIto, &colors_);
      break;
    case PaletteId::kTolBright:
      append(kTolBright, &colors_);
      break;
    case PaletteId::kTolMuted:
      append(kTolMuted, &colors_);
      break;
    case PaletteId::kExtended:
    default:
      // Up to 7 live states this is Okabe-Ito exactly; beyond, no 16-colour set is safe for every
      // observer, and Tol's muted set at least keeps its own 9 apart.
      id_ = PaletteId::kExtended;
      append(kOkabeIto, &colors_);
      append(kTolMuted, &colors_);
      break;
  }
}

Rgb Palette::color(std::size_t slot) const { return colors_[slot % colors_.size()]; }

std::string Palette::name(PaletteId id) {
  switch (id) {
    case PaletteId::kOkabeIto:
      return "Okabe-Ito (7)";
    case PaletteId::kTolBright:
      return "Tol bright (6)";
    case PaletteId::kTolMuted:
      return "Tol muted (9)";
    case PaletteId::kExtended:
    default:
      return "Okabe-Ito + Tol muted (16)";
  }
}

std::vector<PaletteId> Palette::all() {
  return {PaletteId::kExtended, PaletteId::kOkabeIto, PaletteId::kTolBright, PaletteId::kTolMuted};
}

Rgb Palette::removedColor() { return rgbFromHex(kTolGrey); }

Rgb shadeByBelief(const Rgb& c, double probability) {
  const double p = std::isnan(probability) ? 0.0 : std::min(1.0, std::max(0.0, probability));
  const float factor = kMinShade + (1.0f - kMinShade) * static_cast<float>(p);
  Rgb out;
  out.r = c.r * factor;
  out.g = c.g * factor;
  out.b = c.b * factor;
  return out;
}

bool StateColorRegistry::applyMap(double map_stamp, const std::vector<std::uint32_t>& state_ids,
                                  const std::vector<IdLineage>& lineage) {
  if (std::isnan(map_stamp)) return false;
  const std::set<std::uint32_t> ids(state_ids.begin(), state_ids.end());
  bool changed = false;
  // Successors first: whichever version this is, its lineage tells where its removed ids went.
  for (const IdLineage& e : lineage) {
    if (e.old_id == e.new_id || !(e.fraction > 0.0) || ids.count(e.new_id) == 0) continue;
    auto it = successor_.find(e.old_id);
    if (it == successor_.end() || e.fraction > it->second.second ||
        (e.fraction == it->second.second && e.new_id < it->second.first)) {
      successor_[e.old_id] = {e.new_id, e.fraction};
      changed = true;
    }
  }
  if (have_map_ && map_stamp < newest_map_stamp_) {
    // An older version: whatever it lists and the newest does not is gone. Unknown ids were grey
    // and stay grey, so no colour changes.
    for (std::uint32_t id : ids) known_.emplace(id, false);
    if (changed) ++version_;
    return changed;
  }
  if (!have_map_ || map_stamp > newest_map_stamp_) {
    freed_slot_.clear();
    fresh_.clear();
  }
  have_map_ = true;
  newest_map_stamp_ = map_stamp;

  for (auto it = slots_.begin(); it != slots_.end();) {
    if (ids.count(it->first) == 0) {
      known_[it->first] = false;
      freed_slot_[it->first] = it->second;
      it = slots_.erase(it);
      changed = true;
    } else {
      ++it;
    }
  }
  std::set<int> used;
  for (const auto& entry : slots_) used.insert(entry.second);
  for (std::uint32_t id : ids) {  // ascending: the assignment does not depend on message order
    if (slots_.count(id) != 0) continue;
    int slot = 0;
    while (used.count(slot) != 0) ++slot;
    used.insert(slot);
    slots_[id] = slot;
    known_[id] = true;
    fresh_[id] = true;
    changed = true;
  }
  // Hand-over: a state new in this version that is the successor of one it removed takes that
  // one's slot (largest share first), if no live state holds it.
  std::vector<IdLineage> order(lineage.begin(), lineage.end());
  std::stable_sort(order.begin(), order.end(),
                   [](const IdLineage& a, const IdLineage& b) { return a.fraction > b.fraction; });
  for (const IdLineage& e : order) {
    const auto freed = freed_slot_.find(e.old_id);
    const auto fresh = fresh_.find(e.new_id);
    const auto succ = successor_.find(e.old_id);
    if (freed == freed_slot_.end() || fresh == fresh_.end() || succ == successor_.end() ||
        succ->second.first != e.new_id)
      continue;
    // Held by another state new in this version: they swap; held by an older live state: keep.
    std::uint32_t holder = e.new_id;
    for (const auto& entry : slots_)
      if (entry.second == freed->second) holder = entry.first;
    if (holder != e.new_id) {
      if (fresh_.count(holder) == 0) continue;
      slots_[holder] = slots_[e.new_id];
    }
    slots_[e.new_id] = freed->second;
    freed_slot_.erase(freed);
    fresh_.erase(fresh);
    changed = true;
  }
  if (changed) ++version_;
  return changed;
}

std::uint32_t StateColorRegistry::resolve(std::uint32_t id) const {
  std::uint32_t at = id;
  // Each step follows a strictly later re-fit, so a chain cannot loop; the bound guards bad input.
  for (std::size_t step = 0; step <= successor_.size(); ++step) {
    if (slots_.count(at) != 0) return at;
    const auto it = successor_.find(at);
    if (it == successor_.end()) break;
    at = it->second.first;
  }
  return slots_.count(at) != 0 ? at : id;
}

bool StateColorRegistry::noteClock(double now) {
  if (std::isnan(now)) return false;
  const bool jumped_back = have_clock_ && now < last_clock_;
  have_clock_ = true;
  last_clock_ = now;
  if (!jumped_back) return false;
  clear();
  have_clock_ = true;
  last_clock_ = now;
  return true;
}

void StateColorRegistry::clear() {
  slots_.clear();
  known_.clear();
  successor_.clear();
  freed_slot_.clear();
  fresh_.clear();
  have_map_ = false;
  newest_map_stamp_ = 0.0;
  have_clock_ = false;
  last_clock_ = 0.0;
  ++version_;
}

StateLife StateColorRegistry::life(std::uint32_t id) const {
  const auto it = known_.find(id);
  if (it == known_.end()) return StateLife::kUnknown;
  return it->second ? StateLife::kLive : StateLife::kRemoved;
}

int StateColorRegistry::slot(std::uint32_t id) const {
  const auto it = slots_.find(id);
  return it == slots_.end() ? -1 : it->second;
}

Rgb StateColorRegistry::color(std::uint32_t id, const Palette& palette) const {
  const int s = slot(resolve(id));
  return s < 0 ? Palette::removedColor() : palette.color(static_cast<std::size_t>(s));
}

}  // namespace rviz_plugins
}  // namespace topo_em
