// A replaced global operator new for this test binary: counts every allocation (kept in its own
// translation unit so the compiler never pairs an inlined new with a free()).
#include <atomic>
#include <cstdlib>
#include <new>

namespace dservo::testing {
std::atomic<long> g_allocations{0};
long allocation_count() {
  return g_allocations.load(std::memory_order_relaxed);
}
}  // namespace dservo::testing

void* operator new(std::size_t n) {
  dservo::testing::g_allocations.fetch_add(1, std::memory_order_relaxed);
  if (void* p = std::malloc(n == 0 ? 1 : n)) return p;
  throw std::bad_alloc();
}
void* operator new[](std::size_t n) {
  return operator new(n);
}
void operator delete(void* p) noexcept {
  std::free(p);
}
void operator delete[](void* p) noexcept {
  std::free(p);
}
void operator delete(void* p, std::size_t) noexcept {
  std::free(p);
}
void operator delete[](void* p, std::size_t) noexcept {
  std::free(p);
}
