// What a fresh page costs (docs/performance.md, "Huge pages, measured again"): maps
// SIZE MiB (default 1024), advises it into huge pages or not, touches one byte a page,
// memsets it, unmaps it; four times in one process. The first round is what a program's
// first use of memory costs; the later ones, memory the kernel has just had back.
//
//   build/bench/page_touch huge|small [SIZE_MIB]
#include <sys/mman.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>

int main(int argc, char** argv) {
  if (argc < 2 || (std::string(argv[1]) != "huge" && std::string(argv[1]) != "small")) {
    std::fprintf(stderr, "usage: page_touch huge|small [SIZE_MIB]\n");
    return 1;
  }
  const bool huge = std::string(argv[1]) == "huge";
  const std::size_t n = (argc > 2 ? std::strtoull(argv[2], nullptr, 10) : 1024) << 20;
  using Clock = std::chrono::steady_clock;
  for (int round = 0; round < 4; ++round) {
    const auto t0 = Clock::now();
    void* m = mmap(nullptr, n, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
    if (m == MAP_FAILED) {
      std::perror("mmap");
      return 1;
    }
    char* p = static_cast<char*>(m);
    madvise(p, n, huge ? MADV_HUGEPAGE : MADV_NOHUGEPAGE);
    for (std::size_t i = 0; i < n; i += 4096) p[i] = 1;
    const auto t1 = Clock::now();
    std::memset(p, 2, n);
    const auto t2 = Clock::now();
    munmap(p, n);
    std::printf("%s pages, round %d: first touch %.3f s, memset %.3f s\n", huge ? "huge" : "4 KiB", round + 1,
                std::chrono::duration<double>(t1 - t0).count(), std::chrono::duration<double>(t2 - t1).count());
  }
  return 0;
}
