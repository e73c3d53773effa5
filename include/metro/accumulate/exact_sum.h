#pragma once
// ExactSum: an exact accumulator of doubles whose result is the correctly rounded
// (round-to-nearest-even) value of the exact sum of everything added.
//
// It is a fixed-point "small superaccumulator" in the manner of Neal, "Fast exact
// summation using small and large superaccumulators" (2015): 67 signed 64-bit chunks,
// chunk i standing for 2^(32 i - 1074), so that every finite double is an exact integer
// combination of three adjacent chunks. Adding costs a few integer operations and never
// rounds; carries are propagated only every 2^30 additions and before reading the result.
// Because integer addition is associative, the result is the same bits for any order of
// additions, any split into partial sums and any merge order: what makes metro's
// totals independent of threads, chunk sizes and resumes (SPEC.md, "Sums are
// reproducible and accurate"). It is also more accurate than the paper's fan-in sum.
//
// Non-finite inputs are recorded and make the result NaN or +-inf as IEEE addition would.

#include <array>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <utility>

namespace metro {

class ExactSum {
public:
  static constexpr int kChunks = 67;

  void add(double x) {
    std::uint64_t u;
    std::memcpy(&u, &x, 8);
    const auto e = static_cast<unsigned>((u >> 52) & 0x7ff);
    std::uint64_t m = u & ((std::uint64_t(1) << 52) - 1);
    unsigned shift;
    if (e - 1 < 0x7fe) {  // a normal number, the common case
      m |= std::uint64_t(1) << 52;
      shift = e - 1;
    } else if (e == 0) {
      if (m == 0) return;  // +-0
      shift = 0;           // subnormal
    } else {
      add_special(x);
      return;
    }
    // m 2^shift in three 32-bit digits from chunk i: the low 64 bits of m << s and the
    // bits shifted past them (m < 2^53, s < 32: at most 21 of them).
    const unsigned i = shift >> 5, s = shift & 31;
    const std::uint64_t lo = m << s, hi = (m >> 1) >> (63 - s);
    // Negated without a branch for a negative x: (v ^ -1) - (-1) = -v.
    const auto neg = -static_cast<std::int64_t>(u >> 63);
    chunk_[i] += (static_cast<std::int64_t>(lo & 0xffffffffu) ^ neg) - neg;
    chunk_[i + 1] += (static_cast<std::int64_t>(lo >> 32) ^ neg) - neg;
    chunk_[i + 2] += (static_cast<std::int64_t>(hi) ^ neg) - neg;
    if (++adds_ >= kAddsBeforeCarry) normalize();
  }

  // The same, faster for a positive normal number (a magnitude times a weight), which skips
  // the sign's negation; anything else (negative, zero, subnormal, inf, NaN) goes to add().
  void add_nonnegative(double x) {
    std::uint64_t u;
    std::memcpy(&u, &x, 8);
    const auto e = static_cast<unsigned>(u >> 52);  // the sign bit is in e: negatives go to add()
    if (e - 1 >= 0x7fe) {
      add(x);
      return;
    }
    const std::uint64_t m = (u & ((std::uint64_t(1) << 52) - 1)) | (std::uint64_t(1) << 52);
    const unsigned shift = e - 1, i = shift >> 5, s = shift & 31;
    const std::uint64_t lo = m << s, hi = (m >> 1) >> (63 - s);
    chunk_[i] += static_cast<std::int64_t>(lo & 0xffffffffu);
    chunk_[i + 1] += static_cast<std::int64_t>(lo >> 32);
    chunk_[i + 2] += static_cast<std::int64_t>(hi);
    if (++adds_ >= kAddsBeforeCarry) normalize();
  }

  // Adds another accumulator exactly.
  void add(const ExactSum& o) {
    ExactSum b = o;
    b.normalize();
    normalize();
    for (int i = 0; i < kChunks; ++i) chunk_[i] += b.chunk_[i];
    adds_ = 2;
    nan_ |= b.nan_;
    pos_inf_ |= b.pos_inf_;
    neg_inf_ |= b.neg_inf_;
    normalize();
  }

  ExactSum& operator+=(double x) {
    add(x);
    return *this;
  }
  ExactSum& operator+=(const ExactSum& o) {
    add(o);
    return *this;
  }

  // This sum times k (|k| < 2^31), exactly: the digits multiplied, carries propagated later.
  ExactSum scaled(std::int32_t k) const {
    ExactSum r = *this;
    r.adds_ = 1;
    r.normalize();  // digits in [0, 2^32) but the top one: a product fits 63 bits
    for (auto& c : r.chunk_) c *= k;
    r.adds_ = 1;
    if (k == 0) r.pos_inf_ = r.neg_inf_ = false;
    if (k < 0) std::swap(r.pos_inf_, r.neg_inf_);
    return r;
  }
  // The correctly rounded sum.
  double value() const;

  bool is_zero() const;

  // Canonical state (after carry propagation): for storing the accumulator in a run file
  // and reading it back. kStateWords 64-bit words.
  static constexpr int kStateWords = kChunks + 1;
  std::array<std::int64_t, kStateWords> state() const;
  static ExactSum from_state(const std::array<std::int64_t, kStateWords>& s);

  bool operator==(const ExactSum& o) const { return state() == o.state(); }

private:
  static constexpr std::uint32_t kAddsBeforeCarry = 1u << 30;

  void normalize() {
    if (adds_ == 0) return;
    for (int i = 0; i < kChunks - 1; ++i) {
      const std::int64_t carry = chunk_[i] >> 32;  // arithmetic: floor(chunk / 2^32)
      chunk_[i] -= static_cast<std::int64_t>(static_cast<std::uint64_t>(carry) << 32);
      chunk_[i + 1] += carry;
    }
    adds_ = 0;
  }
  void add_special(double x) {
    if (std::isnan(x)) nan_ = true;
    else if (x > 0) pos_inf_ = true;
    else neg_inf_ = true;
  }

  std::array<std::int64_t, kChunks> chunk_{};
  std::uint32_t adds_ = 0;
  bool nan_ = false, pos_inf_ = false, neg_inf_ = false;
};

}  // namespace metro
