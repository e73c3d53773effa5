#include "metro/core/memory_budget.h"

#include <malloc.h>
#include <sys/resource.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <fstream>

#include "metro/core/error.h"
#include "metro/core/parse_number.h"

namespace metro {

std::uint64_t physical_memory_bytes() {
  long pages = ::sysconf(_SC_PHYS_PAGES), size = ::sysconf(_SC_PAGE_SIZE);
  if (pages <= 0 || size <= 0) return std::uint64_t(4) << 30;
  return static_cast<std::uint64_t>(pages) * static_cast<std::uint64_t>(size);
}

std::uint64_t cgroup_memory_limit_bytes() {
  for (const char* path : {"/sys/fs/cgroup/memory.max", "/sys/fs/cgroup/memory/memory.limit_in_bytes"}) {
    std::ifstream in(path);
    std::string s;
    if (in >> s) {
      std::uint64_t v;
      if (parse_uint64(s, v) && v < (std::uint64_t(1) << 60)) return v;
    }
  }
  return 0;
}

std::uint64_t default_memory_limit() {
  std::uint64_t ram = physical_memory_bytes();
  std::uint64_t cg = cgroup_memory_limit_bytes();
  if (cg) ram = std::min(ram, cg);
  return std::max(kMinMemoryLimit, ram / 2);
}

std::uint64_t parse_size(const std::string& text, const std::string& option) {
  std::string s = text;
  auto bad = [&]() -> UsageError {
    return UsageError("invalid size '" + text + "' for " + option + " (expected e.g. 512M, 4G or a number of bytes)");
  };
  if (s.empty()) throw bad();
  std::string up;
  for (char c : s) up.push_back(static_cast<char>(std::toupper(static_cast<unsigned char>(c))));
  if (up.size() > 2 && up.compare(up.size() - 2, 2, "IB") == 0) up.resize(up.size() - 2);
  else if (up.size() > 1 && up.back() == 'B' && std::isalpha(static_cast<unsigned char>(up[up.size() - 2])))
    up.pop_back();
  double mult = 1;
  if (!up.empty() && std::isalpha(static_cast<unsigned char>(up.back()))) {
    switch (up.back()) {
      case 'K': mult = 1024.0; break;
      case 'M': mult = 1024.0 * 1024; break;
      case 'G': mult = 1024.0 * 1024 * 1024; break;
      case 'T': mult = 1024.0 * 1024 * 1024 * 1024; break;
      case 'B': mult = 1; break;
      default: throw bad();
    }
    up.pop_back();
  }
  double v;
  if (!parse_double(up, v) || !(v > 0) || !std::isfinite(v)) throw bad();
  double bytes = std::floor(v * mult);
  if (bytes > 9.0e18) throw bad();
  return static_cast<std::uint64_t>(bytes);
}

std::string format_size(std::uint64_t bytes) {
  const char* units[] = {"B", "K", "M", "G", "T"};
  double v = static_cast<double>(bytes);
  int u = 0;
  while (v >= 1024 && u < 4) {
    v /= 1024;
    ++u;
  }
  char b[32];
  if (u == 0) std::snprintf(b, sizeof b, "%llu", static_cast<unsigned long long>(bytes));
  else std::snprintf(b, sizeof b, "%.4g%s", v, units[u]);
  return b;
}

std::uint64_t peak_rss_bytes() {
  struct rusage ru {};
  ::getrusage(RUSAGE_SELF, &ru);
  return static_cast<std::uint64_t>(ru.ru_maxrss) * 1024;
}

void keep_freed_memory(std::uint64_t budget) {
  if (budget < (std::uint64_t(1) << 30)) return;  // (malloc's own rules: the resident set matters most)
  mallopt(M_MMAP_THRESHOLD, 32 << 20);            // (glibc's largest)
  mallopt(M_TRIM_THRESHOLD, static_cast<int>(std::min<std::uint64_t>(budget / 64, std::uint64_t(1) << 30)));
}

MemoryPlan plan_memory(std::uint64_t total) {
  MemoryPlan m;
  m.total = total;
  const double t = static_cast<double>(total);
  m.ingest = static_cast<std::size_t>(MemoryShares::ingest * t);
  m.store_in_memory = static_cast<std::size_t>(MemoryShares::store_in_memory * t);
  m.index = static_cast<std::size_t>(MemoryShares::index * t);
  m.chunk = static_cast<std::size_t>(MemoryShares::chunk * t);
  m.verify = static_cast<std::size_t>(MemoryShares::verify * t);
  return m;
}

}  // namespace metro
