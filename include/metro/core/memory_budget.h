#pragma once
// The memory budget (--memory-limit): parsing, the default, and how much of it each
// part of a run gets (docs/memory.md).

#include <cstdint>
#include <string>

namespace metro {

// Installed RAM, and the cgroup (v2 or v1) limit of this process, 0 if none.
std::uint64_t physical_memory_bytes();
std::uint64_t cgroup_memory_limit_bytes();
// The default --memory-limit: half of the smaller of the two.
std::uint64_t default_memory_limit();
// The smallest budget metro accepts.
constexpr std::uint64_t kMinMemoryLimit = std::uint64_t(32) << 20;

// "512M", "4G", "1.5G", "64k", "123456" (bytes); K, M, G, T are powers of 1024 and an
// optional trailing "B"/"iB" is accepted. Throws UsageError.
std::uint64_t parse_size(const std::string& text, const std::string& option);
// 1536 MiB -> "1.5G"
std::string format_size(std::uint64_t bytes);

// The process's peak resident set so far (getrusage), in bytes.
std::uint64_t peak_rss_bytes();

}  // namespace metro
