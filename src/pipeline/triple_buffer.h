#pragma once
// Latest-value hand-over between one writer thread and one reader thread, lock-free and
// wait-free on both sides: three preallocated T's; the writer fills its back buffer and
// publishes it; the reader, when it wants (e.g. between two frames), takes the most recently
// published one. Neither side ever sees a buffer the other is writing, so a reader never uses a
// half-written value ("torn frame").
//
// Used for the photometric correction tables (DESIGN.md §4): the calibration thread bakes a new
// inverse-response LUT and 1/V map into back() and publish()es it; the photometric stage calls
// acquire() once per frame, before rectifying, and uses front() for the whole frame.
//
// Protocol: `middle_` holds the index of the buffer between the two sides plus a "fresh" bit.
// publish() exchanges the writer's back index with it (fresh set); acquire() exchanges the
// reader's front index with it only when the fresh bit is set. The exchanges are acq_rel so that
// the writes to a buffer happen-before its reads on the other side.
//
// Thread-safety: back()/publish() on one writer thread, front()/acquire() on one reader thread.
// T is default-constructed three times at construction and never reallocated here; to give T
// storage (an image), call init() before the threads start.

#include <array>
#include <atomic>
#include <cstdint>

namespace lumaslam::pipeline {

template <typename T>
class TripleBuffer {
 public:
  TripleBuffer() = default;
  TripleBuffer(const TripleBuffer&) = delete;
  TripleBuffer& operator=(const TripleBuffer&) = delete;
  TripleBuffer(TripleBuffer&&) = delete;
  TripleBuffer& operator=(TripleBuffer&&) = delete;
  ~TripleBuffer() = default;

  // Single-threaded set-up: f(T&) on each of the three buffers (allocate their storage).
  template <typename F>
  void init(F&& f) {
    for (T& b : buffers_) {
      f(b);
    }
  }

  // Writer side.
  T& back() { return buffers_[back_]; }
  void publish() {
    const std::uint32_t old = middle_.exchange(back_ | kFresh, std::memory_order_acq_rel);
    back_ = old & kIndexMask;
    published_.fetch_add(1, std::memory_order_relaxed);
  }

  // Reader side: true when a newer value was taken (front() changed).
  bool acquire() {
    if ((middle_.load(std::memory_order_relaxed) & kFresh) == 0U) {
      return false;
    }
    const std::uint32_t old = middle_.exchange(front_, std::memory_order_acq_rel);
    front_ = old & kIndexMask;
    return true;
  }
  [[nodiscard]] const T& front() const { return buffers_[front_]; }
  // Reader side: a newer value waits for acquire().
  [[nodiscard]] bool pending() const {
    return (middle_.load(std::memory_order_relaxed) & kFresh) != 0U;
  }
  // True until the writer has published at least once (front() is the default value).
  [[nodiscard]] bool empty() const { return published_.load(std::memory_order_relaxed) == 0; }

 private:
  static constexpr std::uint32_t kFresh = 4U;
  static constexpr std::uint32_t kIndexMask = 3U;

  std::array<T, 3> buffers_{};
  std::uint32_t back_ = 0;                // writer-owned
  std::uint32_t front_ = 1;               // reader-owned
  std::atomic<std::uint32_t> middle_{2};  // shared
  std::atomic<std::uint64_t> published_{0};
};

}  // namespace lumaslam::pipeline
