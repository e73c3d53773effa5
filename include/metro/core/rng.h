#pragma once
// Counter-based random numbers: every random choice of metro is a pure function of
// (seed, stream, face index, draw index), so that the samples do not depend on chunk sizes,
// thread counts, processing order or a resume. Philox4x32-10 (Salmon, Moraes, Dror, Shaw,
// "Parallel random numbers: as easy as 1, 2, 3", SC 2011), the generator of Random123 and
// of cuRAND, which passes BigCrush.

#include <array>
#include <cstdint>

namespace metro {

// Streams keep unrelated choices apart.
enum class RngStream : std::uint32_t {
  sample_forward = 0,   // sampling of A
  sample_backward = 1,  // sampling of B (-s)
  verify_forward = 2,   // --verify's choice of samples
  verify_backward = 3,
};

inline std::array<std::uint32_t, 4> philox4x32(std::array<std::uint32_t, 4> ctr, std::array<std::uint32_t, 2> key) {
  constexpr std::uint32_t M0 = 0xD2511F53u, M1 = 0xCD9E8D57u, W0 = 0x9E3779B9u, W1 = 0xBB67AE85u;
  for (int round = 0; round < 10; ++round) {
    const std::uint64_t p0 = static_cast<std::uint64_t>(M0) * ctr[0];
    const std::uint64_t p1 = static_cast<std::uint64_t>(M1) * ctr[2];
    ctr = {static_cast<std::uint32_t>(p1 >> 32) ^ ctr[1] ^ key[0], static_cast<std::uint32_t>(p1),
           static_cast<std::uint32_t>(p0 >> 32) ^ ctr[3] ^ key[1], static_cast<std::uint32_t>(p0)};
    key[0] += W0;
    key[1] += W1;
  }
  return ctr;
}

class CounterRng {
public:
  CounterRng(std::uint64_t seed, RngStream stream)
      : key_{static_cast<std::uint32_t>(seed), static_cast<std::uint32_t>(seed >> 32)},
        stream_(static_cast<std::uint32_t>(stream)) {}

  // 64 random bits for (face, draw).
  std::uint64_t bits(std::uint64_t face, std::uint32_t draw) const {
    auto r = philox4x32({static_cast<std::uint32_t>(face), static_cast<std::uint32_t>(face >> 32), draw, stream_}, key_);
    return (static_cast<std::uint64_t>(r[0]) << 32) | r[1];
  }
  // Uniform in [0, 1) with 53 random bits.
  double uniform(std::uint64_t face, std::uint32_t draw) const {
    return static_cast<double>(bits(face, draw) >> 11) * (1.0 / 9007199254740992.0);
  }

private:
  std::array<std::uint32_t, 2> key_;
  std::uint32_t stream_;
};

}  // namespace metro
