#pragma once
// The fixed frame pool (DESIGN.md §2): every FrameSlot is allocated once in create(); the
// per-frame path only moves slot indices around.
//
// Why a bitmap free set and per-slot reference counts: a slot is taken by the producer (the
// source thread) but returned by whichever reader finishes last — the last stage, the producer
// itself when it drops the oldest ring entry, or later a keyframe store that addRef()'d it. So
// release() is multi-producer while acquire() is (in practice) single-consumer; an atomic bitmap
// handles any mix of threads without a lock and without ABA problems (a bit is either set or
// not). release() publishes the slot with release ordering and acquire() takes it with acquire,
// so everything the last reader did happens-before the next writer.
//
// Exhaustion is not absorbed: acquire() returns kInvalidSlot and counts it, and the runner
// reports it (PX4 habit: a counter for every bad path).
//
// Thread-safety: thread-safe (acquire/addRef/release/counters from any thread). slot(i) access
// is governed by ownership: only the holder of a reference may touch the slot.

#include <atomic>
#include <cstddef>
#include <cstdint>
#include <memory>

#include "core/error.h"
#include "pipeline/frame.h"

namespace lumaslam::pipeline {

struct FramePoolConfig {
  std::uint32_t slots = 8;
  int width = 0;
  int height = 0;
  int pyramid_levels = 1;        // clamped by ImagePyramid (coarsest level >= 8 px)
  std::uint32_t max_tracks = 0;  // ORB track positions a slot carries (front end -> SLAM)
};

class FramePool {
 public:
  static constexpr std::uint32_t kMaxSlots = 1024;

  // Validates the config and allocates every slot.
  static Result<std::unique_ptr<FramePool>> create(const FramePoolConfig& config);

  FramePool(const FramePool&) = delete;
  FramePool& operator=(const FramePool&) = delete;
  FramePool(FramePool&&) = delete;
  FramePool& operator=(FramePool&&) = delete;
  ~FramePool() = default;

  // Takes a free slot with reference count 1, or returns kInvalidSlot (counted as exhausted).
  SlotIndex acquire();
  // Same without counting exhaustion: for a caller that waits for a slot on purpose (offline
  // replay) or that reclaims one elsewhere and counts that itself.
  SlotIndex tryAcquire();
  // Adds a reader (e.g. a keyframe store keeping the frame past the last stage).
  void addRef(SlotIndex i);
  // Drops one reference; at zero the slot returns to the free set. Returns true then.
  bool release(SlotIndex i);

  [[nodiscard]] FrameSlot& slot(SlotIndex i) { return slots_[i]; }
  [[nodiscard]] const FrameSlot& slot(SlotIndex i) const { return slots_[i]; }
  [[nodiscard]] std::uint32_t refCount(SlotIndex i) const {
    return refs_[i].value.load(std::memory_order_acquire);
  }

  [[nodiscard]] std::uint32_t size() const { return config_.slots; }
  // Exact when no thread is acquiring/releasing.
  [[nodiscard]] std::uint32_t freeCount() const;
  [[nodiscard]] std::uint64_t exhaustedCount() const {
    return exhausted_.load(std::memory_order_relaxed);
  }
  [[nodiscard]] const FramePoolConfig& config() const { return config_; }
  // Heap bytes held by the pool (pixel planes and bookkeeping): the frame memory bound.
  [[nodiscard]] std::size_t bytes() const { return bytes_; }

 private:
  struct alignas(kCacheLine) PaddedRef {
    std::atomic<std::uint32_t> value{0};
  };
  explicit FramePool(const FramePoolConfig& config);

  FramePoolConfig config_;
  std::unique_ptr<FrameSlot[]> slots_;
  std::unique_ptr<PaddedRef[]> refs_;  // one cache line each: refs move between stage threads
  std::uint32_t words_ = 0;
  std::unique_ptr<std::atomic<std::uint64_t>[]> free_bits_;  // bit set = slot free
  std::atomic<std::uint64_t> exhausted_{0};
  std::size_t bytes_ = 0;
};

}  // namespace lumaslam::pipeline
