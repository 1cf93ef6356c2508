// Counting replacement of the process allocator (see alloc_counter.h for why and where).
//
// malloc & co. are interposed by defining them in the executable: the dynamic linker resolves
// every malloc call (also those made inside libstdc++, spdlog, OpenCV and glibc itself) to the
// executable's definition first. They forward to __libc_malloc & co., glibc's exported real
// implementations, so no dlsym (which itself allocates) is needed. operator new/delete are
// replaced too and go through the counting malloc, so each allocation is counted exactly once.
#include "pipeline/alloc_counter.h"

#if defined(LUMASLAM_SANITIZER_BUILD)

namespace lumaslam::alloc {
bool available() {
  return false;
}
std::uint64_t threadCount() {
  return 0;
}
std::uint64_t totalCount() {
  return 0;
}
}  // namespace lumaslam::alloc

#else

#include <atomic>
#include <cerrno>
#include <cstddef>
#include <new>

// glibc's real allocator entry points (reserved names: they are glibc's, not ours).
// NOLINTBEGIN(bugprone-reserved-identifier,readability-identifier-naming)
extern "C" {
void* __libc_malloc(std::size_t size);
void* __libc_calloc(std::size_t n, std::size_t size);
void* __libc_realloc(void* p, std::size_t size);
void __libc_free(void* p);
void* __libc_memalign(std::size_t alignment, std::size_t size);
void* __libc_valloc(std::size_t size);
void* __libc_pvalloc(std::size_t size);
}
// NOLINTEND(bugprone-reserved-identifier,readability-identifier-naming)

namespace {

// constinit + initial-exec: the counter is in the executable's static TLS block, so touching it
// from inside malloc neither allocates nor calls __tls_get_addr.
constinit thread_local std::uint64_t t_allocs __attribute__((tls_model("initial-exec"))) = 0;
constinit std::atomic<std::uint64_t> g_allocs{0};

inline void countOne() {
  ++t_allocs;
  g_allocs.fetch_add(1, std::memory_order_relaxed);
}

inline bool isPowerOfTwo(std::size_t a) {
  return a != 0 && (a & (a - 1)) == 0;
}

}  // namespace

namespace lumaslam::alloc {
bool available() {
  return true;
}
std::uint64_t threadCount() {
  return t_allocs;
}
std::uint64_t totalCount() {
  return g_allocs.load(std::memory_order_relaxed);
}
}  // namespace lumaslam::alloc

// NOLINTBEGIN(cppcoreguidelines-no-malloc,readability-identifier-naming)
extern "C" {

void* malloc(std::size_t size) {
  countOne();
  return __libc_malloc(size);
}

void* calloc(std::size_t n, std::size_t size) {
  countOne();
  return __libc_calloc(n, size);
}

void* realloc(void* p, std::size_t size) {
  if (size != 0) {
    countOne();
  }
  return __libc_realloc(p, size);
}

void free(void* p) {
  __libc_free(p);
}

void* memalign(std::size_t alignment, std::size_t size) {
  countOne();
  return __libc_memalign(alignment, size);
}

void* aligned_alloc(std::size_t alignment, std::size_t size) {
  countOne();
  return __libc_memalign(alignment, size);
}

int posix_memalign(void** out, std::size_t alignment, std::size_t size) {
  if (!isPowerOfTwo(alignment) || alignment % sizeof(void*) != 0) {
    return EINVAL;
  }
  countOne();
  void* p = __libc_memalign(alignment, size);
  if (p == nullptr) {
    return ENOMEM;
  }
  *out = p;
  return 0;
}

void* valloc(std::size_t size) {
  countOne();
  return __libc_valloc(size);
}

void* pvalloc(std::size_t size) {
  countOne();
  return __libc_pvalloc(size);
}

}  // extern "C"
// NOLINTEND(cppcoreguidelines-no-malloc,readability-identifier-naming)

namespace {

void* newImpl(std::size_t size) {
  void* p = malloc(size == 0 ? 1 : size);  // NOLINT(cppcoreguidelines-no-malloc)
  if (p == nullptr) {
    throw std::bad_alloc();  // required by the operator new contract
  }
  return p;
}

void* newAlignedImpl(std::size_t size, std::align_val_t al) {
  auto a = static_cast<std::size_t>(al);
  if (a < sizeof(void*)) {
    a = sizeof(void*);
  }
  void* p = memalign(a, size == 0 ? 1 : size);
  if (p == nullptr) {
    throw std::bad_alloc();
  }
  return p;
}

}  // namespace

// NOLINTBEGIN(cppcoreguidelines-no-malloc)
void* operator new(std::size_t size) {
  return newImpl(size);
}
void* operator new[](std::size_t size) {
  return newImpl(size);
}
void* operator new(std::size_t size, const std::nothrow_t& /*tag*/) noexcept {
  return malloc(size == 0 ? 1 : size);
}
void* operator new[](std::size_t size, const std::nothrow_t& /*tag*/) noexcept {
  return malloc(size == 0 ? 1 : size);
}
void* operator new(std::size_t size, std::align_val_t al) {
  return newAlignedImpl(size, al);
}
void* operator new[](std::size_t size, std::align_val_t al) {
  return newAlignedImpl(size, al);
}
void* operator new(std::size_t size, std::align_val_t al, const std::nothrow_t& /*tag*/) noexcept {
  const auto a = static_cast<std::size_t>(al);
  return memalign(a < sizeof(void*) ? sizeof(void*) : a, size == 0 ? 1 : size);
}
void* operator new[](std::size_t size, std::align_val_t al,
                     const std::nothrow_t& /*tag*/) noexcept {
  const auto a = static_cast<std::size_t>(al);
  return memalign(a < sizeof(void*) ? sizeof(void*) : a, size == 0 ? 1 : size);
}

void operator delete(void* p) noexcept {
  free(p);
}
void operator delete[](void* p) noexcept {
  free(p);
}
void operator delete(void* p, std::size_t /*size*/) noexcept {
  free(p);
}
void operator delete[](void* p, std::size_t /*size*/) noexcept {
  free(p);
}
void operator delete(void* p, std::align_val_t /*al*/) noexcept {
  free(p);
}
void operator delete[](void* p, std::align_val_t /*al*/) noexcept {
  free(p);
}
void operator delete(void* p, std::size_t /*size*/, std::align_val_t /*al*/) noexcept {
  free(p);
}
void operator delete[](void* p, std::size_t /*size*/, std::align_val_t /*al*/) noexcept {
  free(p);
}
void operator delete(void* p, const std::nothrow_t& /*tag*/) noexcept {
  free(p);
}
void operator delete[](void* p, const std::nothrow_t& /*tag*/) noexcept {
  free(p);
}
void operator delete(void* p, std::align_val_t /*al*/, const std::nothrow_t& /*tag*/) noexcept {
  free(p);
}
void operator delete[](void* p, std::align_val_t /*al*/, const std::nothrow_t& /*tag*/) noexcept {
  free(p);
}
// NOLINTEND(cppcoreguidelines-no-malloc)

#endif  // LUMASLAM_SANITIZER_BUILD
