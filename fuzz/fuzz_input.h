// Shared by the libFuzzer targets in fuzz/: a front-to-back reader of the fuzzer's bytes and
// the invariant checks every target asserts. A violated invariant calls abort() (after saying
// which), so libFuzzer records the input as a crash like any sanitizer report.
//
// Why a reader of our own rather than FuzzedDataProvider: it reads strictly front to back,
// so the seed files under fuzz/corpus/ can be written by fuzz/make_seeds.py and read by a
// person, and a mutation near the start of an input changes only the first fields.
#pragma once

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <string>
#include <vector>

#include "topo_em/core/free_area.h"

namespace topo_em {
namespace fuzz {

[[noreturn]] inline void violated(const char* what, const char* file, int line) {
  std::fprintf(stderr, "\n==== fuzz invariant violated at %s:%d: %s\n", file, line, what);
  std::abort();
}

#define FUZZ_CHECK(cond)                                            \
  do {                                                              \
    if (!(cond)) ::topo_em::fuzz::violated(#cond, __FILE__, __LINE__); \
  } while (0)

/// Reads the input front to back; past its end every read gives 0 (so any input is valid).
class FuzzInput {
 public:
  FuzzInput(const std::uint8_t* data, std::size_t size) : data_(data), size_(size) {}

  bool empty() const { return pos_ >= size_; }
  std::size_t remaining() const { return empty() ? 0 : size_ - pos_; }

  std::uint8_t u8() { return empty() ? 0 : data_[pos_++]; }
  std::uint16_t u16() { return static_cast<std::uint16_t>(u8() | (u8() << 8)); }
  std::uint32_t u32() { return static_cast<std::uint32_t>(u16()) | (static_cast<std::uint32_t>(u16()) << 16); }
  std::uint64_t u64() { return static_cast<std::uint64_t>(u32()) | (static_cast<std::uint64_t>(u32()) << 32); }
  bool flag() { return (u8() & 1) != 0; }

  double rawDouble() {
    const std::uint64_t bits = u64();
    double d;
    std::memcpy(&d, &bits, sizeof d);
    return d;
  }
  float rawFloat() {
    const std::uint32_t bits = u32();
    float f;
    std::memcpy(&f, &bits, sizeof f);
    return f;
  }

  /// A number that is usually ordinary and sometimes hostile. Selector byte:
  ///   0-31   one of the special values below (NaN, +-Inf, +-1e300, 1e-300, subnormals, ...);
  ///   32-63  any double (8 raw bytes);
  ///   64-255 lo + (hi - lo) * u16 / 65535: a value of the field's own scale.
  double number(double lo, double hi) {
    const std::uint8_t sel = u8();
    if (sel < 32) return special(sel);
    if (sel < 64) return rawDouble();
    return lo + (hi - lo) * (static_cast<double>(u16()) / 65535.0);
  }

  static double special(unsigned k) {
    static const double kSpecial[] = {
        std::numeric_limits<double>::quiet_NaN(),
        std::numeric_limits<double>::infinity(),
        -std::numeric_limits<double>::infinity(),
        0.0,
        -0.0,
        1e300,
        -1e300,
        1e-300,
        -1e-300,
        std::numeric_limits<double>::denorm_min(),
        std::numeric_limits<double>::min(),  // smallest normal
        std::numeric_limits<double>::max(),
        std::numeric_limits<double>::lowest(),
        std::numeric_limits<float>::max(),
        1.0,
        -1.0,
        0.5,
        1e-9,
        1e9,
        3.14159265358979323846,
        6.28318530717958647692,
        std::numeric_limits<double>::epsilon(),
        81.91,  // SICK's no-return code
        -2.0e-310,
    };
    return kSpecial[k % (sizeof(kSpecial) / sizeof(kSpecial[0]))];
  }

  std::string str(std::size_t max_len) {
    const std::size_t n = std::min<std::size_t>(u8(), max_len);
    std::string s;
    for (std::size_t k = 0; k < n && !empty(); ++k) s.push_back(static_cast<char>(u8()));
    return s;
  }

  /// The next n bytes (fewer at the end of the input).
  std::vector<std::uint8_t> bytes(std::size_t n) {
    const std::size_t k = std::min(n, remaining());
    std::vector<std::uint8_t> out(data_ + pos_, data_ + pos_ + k);
    pos_ += k;
    return out;
  }

 private:
  const std::uint8_t* data_;
  std::size_t size_;
  std::size_t pos_ = 0;
};

inline bool finite(double v) { return std::isfinite(v); }

/// FreeAreaReading's documented guarantees: every field finite whatever the input, values in
/// their ranges, zeros when unusable, each reading counted in exactly one category.
inline void checkReading(const core::FreeAreaReading& r, std::size_t readings_given) {
  FUZZ_CHECK(finite(r.area) && finite(r.perimeter) && finite(r.compactness));
  FUZZ_CHECK(finite(r.range_mean) && finite(r.range_std) && finite(r.max_range_ratio));
  FUZZ_CHECK(finite(r.discontinuity_ratio) && finite(r.max_range));
  FUZZ_CHECK(r.area >= 0.0 && r.perimeter >= 0.0 && r.range_std >= 0.0);
  FUZZ_CHECK(r.compactness >= 0.0 && r.compactness <= 1.0);
  FUZZ_CHECK(r.max_range_ratio >= 0.0 && r.max_range_ratio <= 1.0);
  FUZZ_CHECK(r.discontinuity_ratio >= 0.0 && r.discontinuity_ratio <= 1.0);
  if (!r.usable) {
    FUZZ_CHECK(r.area == 0.0 && r.perimeter == 0.0 && r.range_mean == 0.0 && r.range_std == 0.0);
  }
  const core::RangeCounts& k = r.counts;
  FUZZ_CHECK(k.total == readings_given);
  // Only a view without a ranges array (kEmpty with size > 0) has readings in no category.
  if (r.geometry != core::ScanGeometryStatus::kEmpty) FUZZ_CHECK(k.returns + k.no_return + k.dropped == k.total);
  FUZZ_CHECK(k.nan + k.pos_inf + k.neg_inf + k.below_min + k.above_max <= k.total);
}

/// Laser: every used range is at most the cap, so the polygon lies in the disc of radius cap.
inline void checkLaserReading(const core::LaserFreeArea& r, std::size_t beams) {
  checkReading(r, beams);
  if (r.usable) {
    const double disc = 3.14159265358979323846 * r.max_range * r.max_range;
    FUZZ_CHECK(r.area <= disc * (1.0 + 1e-9));
    FUZZ_CHECK(r.range_mean <= r.max_range * (1.0 + 1e-12));
  }
}

}  // namespace fuzz
}  // namespace topo_em
