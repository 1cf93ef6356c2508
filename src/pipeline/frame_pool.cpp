#include "pipeline/frame_pool.h"

#include <algorithm>
#include <bit>
#include <cassert>
#include <string>

namespace lumaslam::pipeline {

Result<std::unique_ptr<FramePool>> FramePool::create(const FramePoolConfig& config) {
  if (config.slots < 2 || config.slots > kMaxSlots) {
    return usageError("frame pool: slots must be in [2, " + std::to_string(kMaxSlots) + "], got " +
                      std::to_string(config.slots));
  }
  if (config.width <= 0 || config.height <= 0 || config.width > 16384 || config.height > 16384) {
    return usageError("frame pool: bad image size " + std::to_string(config.width) + "x" +
                      std::to_string(config.height));
  }
  if (config.pyramid_levels < 1) {
    return usageError("frame pool: pyramid_levels must be >= 1");
  }
  return std::unique_ptr<FramePool>(new FramePool(config));
}

FramePool::FramePool(const FramePoolConfig& config)
    : config_(config),
      slots_(std::make_unique<FrameSlot[]>(config.slots)),
      refs_(std::make_unique<PaddedRef[]>(config.slots)),
      words_((config.slots + 63) / 64),
      free_bits_(std::make_unique<std::atomic<std::uint64_t>[]>(words_)) {
  bytes_ = sizeof(FrameSlot) * config.slots + sizeof(PaddedRef) * config.slots +
           sizeof(std::uint64_t) * words_;
  for (std::uint32_t i = 0; i < config.slots; ++i) {
    FrameSlot& s = slots_[i];
    s.raw.resize(config.width, config.height);
    s.raw.fill(0);
    s.pyramid.allocate(config.width, config.height, config.pyramid_levels);
    s.tracks.assign(config.max_tracks, features::TrackPoint{});
    s.num_tracks = 0;
    bytes_ += s.tracks.capacity() * sizeof(features::TrackPoint);
    bytes_ += s.raw.capacity() * sizeof(std::uint8_t);
    for (int l = 0; l < s.pyramid.levels(); ++l) {
      ImageView<float> lv = s.pyramid.level(l);
      // Touch every page now so the first frames do not page-fault (and mlockall has pages).
      for (int y = 0; y < lv.height(); ++y) {
        float* row = lv.row(y);
        for (int x = 0; x < lv.width(); ++x) {
          row[x] = 0.0F;
        }
      }
      bytes_ += lv.pixelCount() * sizeof(float);
    }
  }
  for (std::uint32_t w = 0; w < words_; ++w) {
    const std::uint32_t first = w * 64;
    const std::uint32_t n = std::min<std::uint32_t>(64, config.slots - first);
    const std::uint64_t bits = n == 64 ? ~std::uint64_t{0} : ((std::uint64_t{1} << n) - 1);
    free_bits_[w].store(bits, std::memory_order_relaxed);
  }
}

SlotIndex FramePool::acquire() {
  const SlotIndex i = tryAcquire();
  if (i == kInvalidSlot) {
    exhausted_.fetch_add(1, std::memory_order_relaxed);
  }
  return i;
}

SlotIndex FramePool::tryAcquire() {
  for (std::uint32_t w = 0; w < words_; ++w) {
    std::uint64_t bits = free_bits_[w].load(std::memory_order_relaxed);
    while (bits != 0) {
      const int b = std::countr_zero(bits);
      const std::uint64_t mask = std::uint64_t{1} << static_cast<unsigned>(b);
      // acquire: pairs with the release in release() so the last reader's writes are visible.
      const std::uint64_t before = free_bits_[w].fetch_and(~mask, std::memory_order_acquire);
      if ((before & mask) != 0) {
        const SlotIndex i = w * 64 + static_cast<SlotIndex>(b);
        refs_[i].value.store(1, std::memory_order_relaxed);
        return i;
      }
      bits = before & ~mask;  // someone else took it; try the others this word still has
    }
  }
  return kInvalidSlot;
}

void FramePool::addRef(SlotIndex i) {
  assert(i < config_.slots);
  [[maybe_unused]] const std::uint32_t before =
      refs_[i].value.fetch_add(1, std::memory_order_relaxed);
  assert(before > 0 && "addRef on a free slot");
}

bool FramePool::release(SlotIndex i) {
  assert(i < config_.slots);
  const std::uint32_t before = refs_[i].value.fetch_sub(1, std::memory_order_acq_rel);
  assert(before > 0 && "release of a free slot");
  if (before != 1) {
    return false;
  }
  free_bits_[i / 64].fetch_or(std::uint64_t{1} << (i % 64), std::memory_order_release);
  return true;
}

std::uint32_t FramePool::freeCount() const {
  std::uint32_t n = 0;
  for (std::uint32_t w = 0; w < words_; ++w) {
    n += static_cast<std::uint32_t>(std::popcount(free_bits_[w].load(std::memory_order_acquire)));
  }
  return n;
}

}  // namespace lumaslam::pipeline
