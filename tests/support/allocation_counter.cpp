#include "allocation_counter.hpp"

#include <atomic>
#include <cstdlib>
#include <new>

// The replaced operator new below is malloc-based, so free() in operator delete is the matching
// release; GCC inlines both and cannot see that.
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"

namespace {
std::atomic<long> g_allocations{0};
// Initial-exec TLS of the executable: reading or bumping it allocates nothing itself.
thread_local long t_allocations = 0;
}  // namespace

namespace fovea::test {
long allocation_count() noexcept { return g_allocations.load(); }
long thread_allocation_count() noexcept { return t_allocations; }
}  // namespace fovea::test

void* operator new(std::size_t size) {
  g_allocations.fetch_add(1, std::memory_order_relaxed);
  ++t_allocations;
  if (void* p = std::malloc(size == 0 ? 1 : size)) return p;
  throw std::bad_alloc();
}
void* operator new[](std::size_t size) { return operator new(size); }
void* operator new(std::size_t size, const std::nothrow_t&) noexcept {
  g_allocations.fetch_add(1, std::memory_order_relaxed);
  ++t_allocations;
  return std::malloc(size == 0 ? 1 : size);
}
void* operator new[](std::size_t size, const std::nothrow_t& t) noexcept {
  return operator new(size, t);
}
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }
