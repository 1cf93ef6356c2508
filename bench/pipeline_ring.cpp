// Frames/s of slot indices through the SPSC ring between two threads, against a bounded
// std::mutex + std::condition_variable std::deque queue measured in the same run; plus the
// single-thread push+pop cost. items_per_second is the figure to compare.
//
//   build/<dir>/bench/pipeline_ring_bench --benchmark_min_time=0.5
#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <mutex>
#include <thread>

#include <benchmark/benchmark.h>

#include "pipeline/spsc_ring.h"

namespace {

using lumaslam::pipeline::kInvalidSlot;
using lumaslam::pipeline::SlotIndex;
using lumaslam::pipeline::SpscRing;

constexpr std::uint32_t kBatch = 1 << 14;

// Lossless ring throughput: the producer spins on tryPush when full (only for measuring the
// hop; the pipeline itself drops instead), the consumer spins on tryPop.
void BM_SpscRingTwoThreads(benchmark::State& state) {
  SpscRing ring(static_cast<std::uint32_t>(state.range(0)));
  std::atomic<bool> done{false};
  std::uint64_t consumed = 0;
  std::thread consumer([&] {
    SlotIndex v = kInvalidSlot;
    for (;;) {
      if (ring.tryPop(v)) {
        ++consumed;
      } else if (done.load(std::memory_order_acquire)) {
        while (ring.tryPop(v)) {
          ++consumed;
        }
        return;
      } else {
        std::this_thread::yield();
      }
    }
  });
  for (auto _ : state) {
    for (std::uint32_t i = 0; i < kBatch; ++i) {
      while (!ring.tryPush(i)) {
        std::this_thread::yield();
      }
    }
  }
  done.store(true, std::memory_order_release);
  consumer.join();
  benchmark::DoNotOptimize(consumed);
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations()) * kBatch);
}
BENCHMARK(BM_SpscRingTwoThreads)->Arg(8)->Arg(1024)->UseRealTime();

// Drop-oldest mode as the source uses it: the producer never waits; items/s counts pushes.
void BM_SpscRingTwoThreadsDropOldest(benchmark::State& state) {
  SpscRing ring(static_cast<std::uint32_t>(state.range(0)));
  std::atomic<bool> done{false};
  std::uint64_t consumed = 0;
  std::thread consumer([&] {
    SlotIndex v = kInvalidSlot;
    while (!done.load(std::memory_order_acquire)) {
      if (ring.tryPop(v)) {
        ++consumed;
      } else {
        std::this_thread::yield();
      }
    }
  });
  std::uint64_t dropped = 0;
  for (auto _ : state) {
    for (std::uint32_t i = 0; i < kBatch; ++i) {
      dropped += ring.push(i).dropped ? 1 : 0;
    }
  }
  done.store(true, std::memory_order_release);
  consumer.join();
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations()) * kBatch);
  state.counters["delivered_frac"] =
      static_cast<double>(consumed) /
      static_cast<double>(static_cast<std::uint64_t>(state.iterations()) * kBatch);
  benchmark::DoNotOptimize(dropped);
}
BENCHMARK(BM_SpscRingTwoThreadsDropOldest)->Arg(8)->UseRealTime();

// The conventional alternative: a bounded deque behind a mutex with two condition variables.
class MutexQueue {
 public:
  explicit MutexQueue(std::size_t capacity) : capacity_(capacity) {}
  void push(SlotIndex v) {
    std::unique_lock<std::mutex> lock(mutex_);
    not_full_.wait(lock, [&] { return queue_.size() < capacity_; });
    queue_.push_back(v);
    lock.unlock();
    not_empty_.notify_one();
  }
  bool pop(SlotIndex& v, const std::atomic<bool>& done) {
    std::unique_lock<std::mutex> lock(mutex_);
    not_empty_.wait(lock, [&] { return !queue_.empty() || done.load(); });
    if (queue_.empty()) {
      return false;
    }
    v = queue_.front();
    queue_.pop_front();
    lock.unlock();
    not_full_.notify_one();
    return true;
  }
  void wake() {
    const std::lock_guard<std::mutex> lock(mutex_);
    not_empty_.notify_all();
  }

 private:
  std::size_t capacity_;
  std::mutex mutex_;
  std::condition_variable not_full_;
  std::condition_variable not_empty_;
  std::deque<SlotIndex> queue_;
};

void BM_MutexCondvarQueueTwoThreads(benchmark::State& state) {
  MutexQueue queue(static_cast<std::size_t>(state.range(0)));
  std::atomic<bool> done{false};
  std::uint64_t consumed = 0;
  std::thread consumer([&] {
    SlotIndex v = kInvalidSlot;
    while (queue.pop(v, done)) {
      ++consumed;
    }
  });
  for (auto _ : state) {
    for (std::uint32_t i = 0; i < kBatch; ++i) {
      queue.push(i);
    }
  }
  done.store(true);
  queue.wake();
  consumer.join();
  benchmark::DoNotOptimize(consumed);
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations()) * kBatch);
}
BENCHMARK(BM_MutexCondvarQueueTwoThreads)->Arg(8)->Arg(1024)->UseRealTime();

void BM_SpscRingPushPopSingleThread(benchmark::State& state) {
  SpscRing ring(8);
  SlotIndex v = 0;
  for (auto _ : state) {
    ring.push(v);
    ring.tryPop(v);
    benchmark::DoNotOptimize(v);
  }
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations()));
}
BENCHMARK(BM_SpscRingPushPopSingleThread);

void BM_MutexQueuePushPopSingleThread(benchmark::State& state) {
  MutexQueue queue(8);
  const std::atomic<bool> done{false};
  SlotIndex v = 0;
  for (auto _ : state) {
    queue.push(v);
    queue.pop(v, done);
    benchmark::DoNotOptimize(v);
  }
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations()));
}
BENCHMARK(BM_MutexQueuePushPopSingleThread);

}  // namespace

BENCHMARK_MAIN();
