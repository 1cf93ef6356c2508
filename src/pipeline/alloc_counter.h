#pragma once
// Heap allocation counting, used to prove the per-frame path allocates nothing after warm-up.
//
// The counting itself lives in the OBJECT library `lumaslam_alloc_counter` (alloc_counter.cpp),
// which replaces global operator new/delete (every variant) and interposes malloc, calloc,
// realloc, posix_memalign, aligned_alloc, memalign, valloc and pvalloc in the executable,
// forwarding to glibc's __libc_* entry points. Only executables link it (the app and the
// allocation test): a library must not replace the process allocator behind its host's back.
//
// Why weak fallbacks: the pipeline library asks for counts (per-thread deltas around each frame)
// whether or not the executable links the counter. lumaslam_pipeline defines these functions as
// weak no-ops reporting available() == false; linking the object library overrides them. In a
// sanitizer build (LUMASLAM_SANITIZER_BUILD) the sanitizer owns malloc, so the counter compiles
// to the same no-op and the allocation test skips.
//
// Thread-safety: thread-safe. threadCount() is the calling thread's own counter (initial-exec
// TLS in the executable, so reading it never allocates); totalCount() is a relaxed atomic.

#include <cstdint>

namespace lumaslam::alloc {

// True when allocations are really being counted in this executable.
bool available();
// Allocations (new, malloc, calloc, realloc, aligned variants) made by the calling thread.
std::uint64_t threadCount();
// Allocations made by all threads since start.
std::uint64_t totalCount();

}  // namespace lumaslam::alloc
