#pragma once
// Lock-free bounded single-producer/single-consumer ring of slot indices (DESIGN.md §2), or of
// any other small integer (SpscRingOf: a GPIO driver's edge time stamps).
//
// The producer never blocks and never waits for the consumer: push() on a full ring drops the
// OLDEST entry and hands its index back to the producer, which must release that slot to the
// pool (ArduPilot's push_force; live frames matter more than stale ones). Drops are counted.
//
// Why the read index is shared: dropping the oldest means the producer advances the read index,
// which the consumer also advances. Both do it with a compare-exchange on `tail_`, and each
// reads the cell *before* its CAS; whoever wins the CAS owns the index it read. The loser simply
// retries (consumer) or finds the ring no longer full (producer: the consumer just made room),
// so the producer does at most one CAS per push (wait-free) and the consumer is lock-free.
// The cells are std::atomic<uint32_t> because a losing reader may read a cell the producer is
// overwriting; its value is discarded, but a plain read would still be a data race.
//
// Correctness sketch: the producer writes cell (h & mask) only when h - tail < capacity, so it
// never writes a cell whose position is still >= tail. A reader that read position t and then
// wins CAS(t -> t+1) therefore read the value stored for position t: a later store into the same
// cell (position t + capacity) requires the producer to have observed tail > t, i.e. after the
// winning CAS. head_ is published with release after the cell store and read with acquire, so
// the slot contents the producer wrote before push() are visible to the consumer that pops it.
//
// Indices are 64-bit and never wrap in practice (2^64 frames). Counters: pushed = head,
// dropped = producer-only counter, popped = tail - dropped (exact when the ring is quiescent).
//
// Thread-safety: thread-safe for exactly one producer thread (push/tryPush/tryDropOldest) and
// one consumer thread (tryPop); the counters may be read from any thread.

#include <atomic>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <new>

#include "pipeline/frame.h"

namespace lumaslam::pipeline {

// The padding between the index cache lines is the point (no false sharing). T: an integer type
// whose atomic is lock-free; Empty: the value of a cell never written (and of dropped_value
// when nothing was dropped).
template <typename T, T Empty>
class SpscRingOf {  // NOLINT(clang-analyzer-optin.performance.Padding)
 public:
  using value_type = T;
  struct PushResult {
    bool dropped = false;     // the ring was full and the oldest entry was removed
    T dropped_value = Empty;  // that entry: the producer now owns it
  };

  // capacity is rounded up to a power of two (minimum 2). Allocates once, here.
  explicit SpscRingOf(std::uint32_t capacity)
      : capacity_(roundUpPow2(capacity)),
        mask_(capacity_ - 1),
        cells_(std::make_unique<std::atomic<T>[]>(capacity_)) {
    for (std::uint32_t i = 0; i < capacity_; ++i) {
      cells_[i].store(Empty, std::memory_order_relaxed);
    }
  }
  SpscRingOf(const SpscRingOf&) = delete;
  SpscRingOf& operator=(const SpscRingOf&) = delete;
  SpscRingOf(SpscRingOf&&) = delete;
  SpscRingOf& operator=(SpscRingOf&&) = delete;
  ~SpscRingOf() = default;

  // Producer. Never fails, never blocks: when full the oldest entry is removed and returned.
  PushResult push(T value) {
    PushResult result;
    const std::uint64_t h = head_.load(std::memory_order_relaxed);
    if (h - cached_tail_ >= capacity_) {
      cached_tail_ = tail_.load(std::memory_order_acquire);
      if (h - cached_tail_ >= capacity_) {
        std::uint64_t t = cached_tail_;
        const T oldest = cells_[t & mask_].load(std::memory_order_relaxed);
        if (tail_.compare_exchange_strong(t, t + 1, std::memory_order_acq_rel,
                                          std::memory_order_acquire)) {
          result.dropped = true;
          result.dropped_value = oldest;
          dropped_.store(dropped_.load(std::memory_order_relaxed) + 1, std::memory_order_relaxed);
          cached_tail_ = t + 1;
        } else {
          cached_tail_ = t;  // the consumer popped concurrently: there is room now
        }
      }
    }
    cells_[h & mask_].store(value, std::memory_order_relaxed);
    head_.store(h + 1, std::memory_order_release);
    return result;
  }

  // Producer. Lossless variant: returns false (and changes nothing) when the ring is full.
  bool tryPush(T value) {
    const std::uint64_t h = head_.load(std::memory_order_relaxed);
    if (h - cached_tail_ >= capacity_) {
      cached_tail_ = tail_.load(std::memory_order_acquire);
      if (h - cached_tail_ >= capacity_) {
        return false;
      }
    }
    cells_[h & mask_].store(value, std::memory_order_relaxed);
    head_.store(h + 1, std::memory_order_release);
    return true;
  }

  // Producer. Removes the oldest entry if there is one (used to reclaim a slot when the pool is
  // exhausted). Counted as a drop.
  bool tryDropOldest(T& out) {
    const std::uint64_t h = head_.load(std::memory_order_relaxed);
    std::uint64_t t = tail_.load(std::memory_order_acquire);
    while (t != h) {
      const T oldest = cells_[t & mask_].load(std::memory_order_relaxed);
      if (tail_.compare_exchange_weak(t, t + 1, std::memory_order_acq_rel,
                                      std::memory_order_acquire)) {
        out = oldest;
        dropped_.store(dropped_.load(std::memory_order_relaxed) + 1, std::memory_order_relaxed);
        cached_tail_ = t + 1;
        return true;
      }
    }
    cached_tail_ = t;
    return false;
  }

  // Consumer. Returns false when empty.
  bool tryPop(T& out) {
    std::uint64_t t = tail_.load(std::memory_order_relaxed);
    for (;;) {
      if (t >= cached_head_) {
        cached_head_ = head_.load(std::memory_order_acquire);
        if (t >= cached_head_) {
          return false;
        }
      }
      const T value = cells_[t & mask_].load(std::memory_order_relaxed);
      if (tail_.compare_exchange_weak(t, t + 1, std::memory_order_acq_rel,
                                      std::memory_order_relaxed)) {
        out = value;
        return true;
      }
      // Lost to a producer drop (or a spurious failure): t now holds the current tail.
    }
  }

  [[nodiscard]] std::uint32_t capacity() const { return capacity_; }
  // Approximate while both sides run; exact when quiescent.
  [[nodiscard]] std::uint64_t sizeApprox() const {
    const std::uint64_t t = tail_.load(std::memory_order_acquire);
    const std::uint64_t h = head_.load(std::memory_order_acquire);
    return h >= t ? h - t : 0;
  }
  [[nodiscard]] bool emptyApprox() const { return sizeApprox() == 0; }
  [[nodiscard]] std::uint64_t pushedCount() const { return head_.load(std::memory_order_acquire); }
  [[nodiscard]] std::uint64_t droppedCount() const {
    return dropped_.load(std::memory_order_relaxed);
  }
  [[nodiscard]] std::uint64_t poppedCount() const {
    return tail_.load(std::memory_order_acquire) - droppedCount();
  }

 private:
  static std::uint32_t roundUpPow2(std::uint32_t v) {
    std::uint32_t c = 2;
    while (c < v && c < (1U << 31)) {
      c <<= 1U;
    }
    return c;
  }

  static_assert(std::atomic<std::uint64_t>::is_always_lock_free, "ring indices must be lock-free");
  static_assert(std::atomic<T>::is_always_lock_free, "ring cells must be lock-free");

  const std::uint32_t capacity_;
  const std::uint64_t mask_;
  const std::unique_ptr<std::atomic<T>[]> cells_;

  // Written by the producer, read by the consumer.
  alignas(kCacheLine) std::atomic<std::uint64_t> head_{0};
  // Advanced by the consumer (pop) and the producer (drop-oldest).
  alignas(kCacheLine) std::atomic<std::uint64_t> tail_{0};
  // Producer-private: last tail it saw (avoids reading the shared line on every push) and drops.
  alignas(kCacheLine) std::uint64_t cached_tail_ = 0;
  std::atomic<std::uint64_t> dropped_{0};
  // Consumer-private: last head it saw.
  alignas(kCacheLine) std::uint64_t cached_head_ = 0;
};

// The frame path's ring of slot indices.
using SpscRing = SpscRingOf<SlotIndex, kInvalidSlot>;

}  // namespace lumaslam::pipeline
