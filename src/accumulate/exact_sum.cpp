#include "metro/accumulate/exact_sum.h"

#include <algorithm>
#include <limits>

namespace metro {

namespace {

// A non-negative big integer in 32-bit limbs: limbs below the top are < 2^32, the top
// limb (index kChunks - 1) may use all its 64 bits.
struct Magnitude {
  static constexpr int kTop = ExactSum::kChunks - 1;
  std::array<std::uint64_t, ExactSum::kChunks> limb{};

  int highest_bit() const {
    for (int i = kTop; i >= 0; --i) {
      if (limb[i]) return 32 * i + 63 - __builtin_clzll(limb[i]);
    }
    return -1;
  }
  bool bit(int pos) const {
    if (pos < 0) return false;
    int i = std::min(pos >> 5, kTop);
    int off = pos - 32 * i;
    return off < 64 && ((limb[i] >> off) & 1);
  }
  // Any set bit strictly below `pos`.
  bool any_below(int pos) const {
    if (pos <= 0) return false;
    int i = std::min(pos >> 5, kTop);
    for (int k = 0; k < i; ++k)
      if (limb[k]) return true;
    int off = pos - 32 * i;
    std::uint64_t mask = off >= 64 ? ~std::uint64_t(0) : (std::uint64_t(1) << off) - 1;
    return (limb[i] & mask) != 0;
  }
};

}  // namespace

double ExactSum::value() const {
  if (nan_ || (pos_inf_ && neg_inf_)) return std::numeric_limits<double>::quiet_NaN();
  if (pos_inf_) return std::numeric_limits<double>::infinity();
  if (neg_inf_) return -std::numeric_limits<double>::infinity();

  ExactSum a = *this;
  a.adds_ = 1;
  a.normalize();
  const bool negative = a.chunk_[kChunks - 1] < 0;
  if (negative) {
    for (auto& c : a.chunk_) c = -c;
    a.adds_ = 1;
    a.normalize();
  }
  Magnitude m;
  for (int i = 0; i < kChunks; ++i) m.limb[i] = static_cast<std::uint64_t>(a.chunk_[i]);

  const int hb = m.highest_bit();
  if (hb < 0) return 0.0;
  double r;
  if (hb < 53) {
    // Fewer than 54 significant bits above 2^-1074: exactly representable.
    std::uint64_t v = m.limb[0] | (m.limb[1] << 32);
    r = std::ldexp(static_cast<double>(v), -1074);
  } else {
    std::uint64_t mant = 0;
    for (int p = hb; p > hb - 53; --p) mant = (mant << 1) | (m.bit(p) ? 1u : 0u);
    const bool round = m.bit(hb - 53);
    const bool sticky = m.any_below(hb - 53);
    int exp2 = hb - 52 - 1074;
    if (round && (sticky || (mant & 1))) {
      ++mant;
      if (mant == (std::uint64_t(1) << 53)) {
        mant >>= 1;
        ++exp2;
      }
    }
    r = std::ldexp(static_cast<double>(mant), exp2);
  }
  return negative ? -r : r;
}

bool ExactSum::is_zero() const {
  if (nan_ || pos_inf_ || neg_inf_) return false;
  ExactSum a = *this;
  a.adds_ = 1;
  a.normalize();
  for (auto c : a.chunk_)
    if (c) return false;
  return true;
}

std::array<std::int64_t, ExactSum::kStateWords> ExactSum::state() const {
  ExactSum a = *this;
  a.adds_ = 1;
  a.normalize();
  std::array<std::int64_t, kStateWords> s{};
  for (int i = 0; i < kChunks; ++i) s[i] = a.chunk_[i];
  s[kChunks] = (nan_ ? 1 : 0) | (pos_inf_ ? 2 : 0) | (neg_inf_ ? 4 : 0);
  return s;
}

ExactSum ExactSum::from_state(const std::array<std::int64_t, kStateWords>& s) {
  ExactSum a;
  for (int i = 0; i < kChunks; ++i) a.chunk_[i] = s[i];
  a.nan_ = s[kChunks] & 1;
  a.pos_inf_ = s[kChunks] & 2;
  a.neg_inf_ = s[kChunks] & 4;
  a.adds_ = 1;
  a.normalize();
  return a;
}

}  // namespace metro
