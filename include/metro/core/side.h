#pragma once
// The two sides of a comparison, and which normal signs their errors.
// The sides: forward samples mesh A against B, backward (-s) B
// against A. Arrays of per-side values are indexed by side_index.

#include <cstddef>

namespace metro {

enum class Side : int { forward = 0, backward = 1 };

constexpr std::size_t side_index(Side s) { return static_cast<std::size_t>(s); }
constexpr Side side_of(std::size_t i) { return i == 0 ? Side::forward : Side::backward; }
// "forward", "backward": the run file's group names, the JSON's keys.
constexpr const char* side_name(Side s) { return s == Side::forward ? "forward" : "backward"; }

// Which normal signs an error (SPEC.md): the pivot's face normal at the sample (Metro's
// rule), or the other mesh's angle-weighted pseudo-normal at the nearest point.
enum class SignFrom { pivot, reference };

}  // namespace metro
