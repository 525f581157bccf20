// The replaced global operator new of dservo_alloc_count (alloc_count.hpp). In its own
// translation unit, so that the compiler never pairs an inlined new with a free().
#include "dservo/app/alloc_count.hpp"

#include <atomic>
#include <cstdlib>
#include <new>

namespace dservo::alloc_count {
namespace {
std::atomic<long> g_allocations{0};
}  // namespace
long total() {
  return g_allocations.load(std::memory_order_relaxed);
}
}  // namespace dservo::alloc_count

void* operator new(std::size_t n) {
  dservo::alloc_count::g_allocations.fetch_add(1, std::memory_order_relaxed);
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
