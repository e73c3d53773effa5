// Large allocations in transparent huge pages, on request (METRO_HUGE_PAGES=1).
//
// metro's big arrays (triangle stores, the grid's triangles and cell references, sample
// buffers) are filled once, front to back, right after they are allocated. In 4 KiB pages
// every first touch is a page fault. Linux backs an madvise(MADV_HUGEPAGE) range with
// 2 MiB pages where it can, one fault per 2 MiB, when transparent huge pages are set to
// "madvise" (Debian's default) or "always"; with "never" the advice is ignored.
//
// Whether that pays depends on the host, and on this project's KVM guests it no longer
// does (docs/performance.md, "Huge pages, measured again"): a fresh 2 MiB page there costs
// far more than its 512 small ones (1 GiB first touched: 1.2-10 s in huge pages, 0.4-0.5 s
// in small ones), the guest's free 2 MiB blocks being the ones handed back to the host.
// They were a win once (the dragon's index build spent 0.65 s of its 1.0 s in small-page
// faults) and are now 1.75 s against 0.25 s. So the advice is off unless the environment
// variable METRO_HUGE_PAGES is 1, read once.
//
// When on, the global operator new (which every std::vector uses) of the programs that
// link this file (the metro executable and bench_sides: src/CMakeLists.txt's
// metro_huge_pages, an opt-in, not part of metro_core) advises the 2 MiB-aligned interior
// of any allocation of 4 MiB or more. Nothing else changes: the memory comes from malloc
// and goes back through free as before. RSS can exceed what is used only inside a
// reserved but untouched 2 MiB page, at most one per allocation's end, since touching any
// byte of a huge page brings in the whole of it.

#ifndef METRO_NO_HUGE_PAGES
#include <sys/mman.h>

#include <atomic>
#include <cstdint>
#include <cstdlib>
#include <new>

namespace {

constexpr std::size_t kHugePage = std::size_t(2) << 20;
constexpr std::size_t kAdviseFrom = std::size_t(4) << 20;

// METRO_HUGE_PAGES=1, read at the first large allocation (-1: not read yet).
std::atomic<int> g_advise{-1};
bool advise() {
  int a = g_advise.load(std::memory_order_relaxed);
  if (a < 0) {
    const char* e = std::getenv("METRO_HUGE_PAGES");
    a = e && e[0] == '1' && e[1] == 0;
    g_advise.store(a, std::memory_order_relaxed);
  }
  return a == 1;
}

void* allocate(std::size_t n) {
  if (n == 0) n = 1;
  for (;;) {
    if (void* p = std::malloc(n)) {
      if (n >= kAdviseFrom && advise()) {
        const auto a = reinterpret_cast<std::uintptr_t>(p);
        const std::uintptr_t lo = (a + kHugePage - 1) & ~(kHugePage - 1);
        const std::uintptr_t hi = (a + n) & ~(kHugePage - 1);
        if (hi > lo) madvise(reinterpret_cast<void*>(lo), hi - lo, MADV_HUGEPAGE);  // advice only
      }
      return p;
    }
    std::new_handler h = std::get_new_handler();
    if (!h) throw std::bad_alloc();
    h();
  }
}

}  // namespace

void* operator new(std::size_t n) { return allocate(n); }
void* operator new[](std::size_t n) { return allocate(n); }
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }
// The nothrow forms too (std::stable_sort's buffer), so that every new of the program pairs
// with these deletes.
void* operator new(std::size_t n, const std::nothrow_t&) noexcept {
  try {
    return allocate(n);
  } catch (...) {
    return nullptr;
  }
}
void* operator new[](std::size_t n, const std::nothrow_t&) noexcept {
  try {
    return allocate(n);
  } catch (...) {
    return nullptr;
  }
}
void operator delete(void* p, const std::nothrow_t&) noexcept { std::free(p); }
void operator delete[](void* p, const std::nothrow_t&) noexcept { std::free(p); }

#endif  // METRO_NO_HUGE_PAGES
