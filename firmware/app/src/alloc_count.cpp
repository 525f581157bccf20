// dservo-fw replaces the global operator new to count allocations made while the loop runs
// (after set_running(true)): the summary reports the count and a test asserts it is 0.
#include <atomic>
#include <cstdlib>
#include <new>

namespace dservo::app {
namespace {
std::atomic<bool> g_running{false};
std::atomic<long> g_after{0};
}  // namespace
void set_running(bool on) {
  g_running.store(on, std::memory_order_release);
}
long allocations_since_running() {
  return g_after.load(std::memory_order_relaxed);
}
}  // namespace dservo::app

void* operator new(std::size_t n) {
  if (dservo::app::g_running.load(std::memory_order_relaxed)) {
    dservo::app::g_after.fetch_add(1, std::memory_order_relaxed);
  }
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
