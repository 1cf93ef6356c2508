#pragma once
// Fixed-bin latency histogram: no allocation, O(1) record, quantiles by a walk over the bins.
//
// Why log-linear bins: stage latencies span 1 µs (a ring hop) to 100 ms (a mapping stall). Eight
// linear sub-bins per power of two keep the relative error of a quantile below 12.5 % over the
// whole int64 range with 496 bins (4 KB), which is plenty for p50/p99 in stats.json. quantile()
// returns the upper edge of the bin, so the reported value never understates the latency.
//
// Thread-safety: single writer (the stage thread that owns it), any number of concurrent readers
// (the bins are relaxed atomics: a reader may see a count that is a few samples old, never a
// torn value). reset() only while no writer runs.

#include <array>
#include <atomic>
#include <bit>
#include <cmath>
#include <cstdint>

namespace lumaslam::pipeline {

class LatencyHistogram {
 public:
  static constexpr int kSubBits = 3;
  static constexpr int kSub = 1 << kSubBits;
  static constexpr int kBins = (64 - kSubBits + 1) * kSub;

  LatencyHistogram() = default;
  LatencyHistogram(const LatencyHistogram&) = delete;
  LatencyHistogram& operator=(const LatencyHistogram&) = delete;
  LatencyHistogram(LatencyHistogram&&) = delete;
  LatencyHistogram& operator=(LatencyHistogram&&) = delete;
  ~LatencyHistogram() = default;

  void record(std::int64_t ns) {
    const std::uint64_t v = ns < 0 ? 0 : static_cast<std::uint64_t>(ns);
    bump(bins_[static_cast<std::size_t>(binOf(v))]);
    bump(count_);
    sum_.store(sum_.load(std::memory_order_relaxed) + v, std::memory_order_relaxed);
    if (v > max_.load(std::memory_order_relaxed)) {
      max_.store(v, std::memory_order_relaxed);
    }
  }

  [[nodiscard]] std::uint64_t count() const { return count_.load(std::memory_order_relaxed); }
  [[nodiscard]] std::int64_t maxNs() const {
    return static_cast<std::int64_t>(max_.load(std::memory_order_relaxed));
  }
  [[nodiscard]] double meanNs() const {
    const std::uint64_t n = count();
    return n == 0
               ? 0.0
               : static_cast<double>(sum_.load(std::memory_order_relaxed)) / static_cast<double>(n);
  }
  // q in [0, 1]; 0 when empty. Upper edge of the bin holding the q-quantile, capped at max.
  [[nodiscard]] std::int64_t quantileNs(double q) const {
    const std::uint64_t n = count();
    if (n == 0) {
      return 0;
    }
    auto rank = static_cast<std::uint64_t>(std::llround(q * static_cast<double>(n)));
    rank = rank < 1 ? 1 : (rank > n ? n : rank);
    std::uint64_t seen = 0;
    for (int b = 0; b < kBins; ++b) {
      seen += bins_[static_cast<std::size_t>(b)].load(std::memory_order_relaxed);
      if (seen >= rank) {
        const std::uint64_t hi = upperEdge(b);
        const std::uint64_t mx = max_.load(std::memory_order_relaxed);
        return static_cast<std::int64_t>(hi < mx ? hi : mx);
      }
    }
    return maxNs();
  }
  [[nodiscard]] std::int64_t p50Ns() const { return quantileNs(0.50); }
  [[nodiscard]] std::int64_t p99Ns() const { return quantileNs(0.99); }

  void reset() {
    for (auto& b : bins_) {
      b.store(0, std::memory_order_relaxed);
    }
    count_.store(0, std::memory_order_relaxed);
    sum_.store(0, std::memory_order_relaxed);
    max_.store(0, std::memory_order_relaxed);
  }

  static int binOf(std::uint64_t v) {
    if (v < kSub) {
      return static_cast<int>(v);
    }
    const int msb = 63 - std::countl_zero(v);
    const auto sub = static_cast<int>((v >> static_cast<unsigned>(msb - kSubBits)) & (kSub - 1));
    return (msb - kSubBits + 1) * kSub + sub;
  }
  static std::uint64_t upperEdge(int bin) {
    if (bin < kSub) {
      return static_cast<std::uint64_t>(bin);
    }
    const int msb = bin / kSub + kSubBits - 1;
    const auto sub = static_cast<std::uint64_t>(bin % kSub);
    const unsigned shift = static_cast<unsigned>(msb - kSubBits);
    const std::uint64_t lower = (static_cast<std::uint64_t>(kSub) + sub) << shift;
    return lower + ((std::uint64_t{1} << shift) - 1);
  }

 private:
  // Single writer: a load+store is enough and avoids a locked read-modify-write per sample.
  static void bump(std::atomic<std::uint64_t>& a) {
    a.store(a.load(std::memory_order_relaxed) + 1, std::memory_order_relaxed);
  }

  std::array<std::atomic<std::uint64_t>, kBins> bins_{};
  std::atomic<std::uint64_t> count_{0};
  std::atomic<std::uint64_t> sum_{0};
  std::atomic<std::uint64_t> max_{0};
};

}  // namespace lumaslam::pipeline
