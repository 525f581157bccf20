// A replaced global operator new that counts allocations while g_count_allocations is set
// (own translation unit, so the compiler does not pair it with inlined frees).
#include <cstdlib>
#include <new>

thread_local bool g_count_allocations = false;
thread_local int g_allocations = 0;

void* operator new(std::size_t n) {
  if (g_count_allocations) ++g_allocations;
  if (void* p = std::malloc(n == 0 ? 1 : n)) return p;
  throw std::bad_alloc();
}
void operator delete(void* p) noexcept {
  std::free(p);
}
void operator delete(void* p, std::size_t) noexcept {
  std::free(p);
}
