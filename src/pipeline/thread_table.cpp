#include "pipeline/thread_table.h"

#include <algorithm>
#include <cerrno>
#include <condition_variable>
#include <cstring>
#include <mutex>
#include <sched.h>
#include <sys/mman.h>
#include <utility>

#include <spdlog/spdlog.h>

namespace lumaslam::pipeline {

namespace {

constexpr std::size_t kMinStack = 64 * kKiB;

int toNative(SchedPolicy p) {
  switch (p) {
    case SchedPolicy::Fifo:
      return SCHED_FIFO;
    case SchedPolicy::Rr:
      return SCHED_RR;
    case SchedPolicy::Other:
      break;
  }
  return SCHED_OTHER;
}

SchedPolicy fromNative(int p) {
  if (p == SCHED_FIFO) {
    return SchedPolicy::Fifo;
  }
  if (p == SCHED_RR) {
    return SchedPolicy::Rr;
  }
  return SchedPolicy::Other;
}

std::string errnoText(int err) {
  // strerrordesc_np is glibc-only; strerror is fine here (start-up, names are static strings).
  return std::string(strerrorname_np(err) != nullptr ? strerrorname_np(err) : "?") + " (" +
         std::strerror(err) + ")";  // NOLINT(concurrency-mt-unsafe)
}

// Logs each distinct kind of fallback once per process at warn, repeats at debug: a 2-core
// board without CAP_SYS_NICE would otherwise print the same line for every thread.
void logFallback(const std::string& thread, const std::string& kind, const std::string& text) {
  static std::mutex mutex;
  static std::vector<std::string> seen;
  const std::lock_guard<std::mutex> lock(mutex);
  if (std::find(seen.begin(), seen.end(), kind) == seen.end()) {
    seen.push_back(kind);
    spdlog::warn("thread '{}': {}", thread, text);
  } else {
    spdlog::debug("thread '{}': {}", thread, text);
  }
}

void appendReason(ThreadOutcome& o, const std::string& r) {
  o.fell_back = true;
  if (!o.reason.empty()) {
    o.reason += "; ";
  }
  o.reason += r;
}

// Runs inside the new thread: apply the spec to itself, then read back the real state.
void applySelf(const ThreadSpec& spec, ThreadOutcome& o) {
  const pthread_t self = pthread_self();
  const std::string short_name = spec.name.substr(0, 15);
  if (!short_name.empty()) {
    pthread_setname_np(self, short_name.c_str());
  }

  if (spec.cpu >= 0) {
    if (spec.cpu >= CPU_SETSIZE) {
      const std::string r = "cpu " + std::to_string(spec.cpu) + " out of range: not pinned";
      appendReason(o, r);
      logFallback(spec.name, "cpu-range", r);
    } else {
      cpu_set_t set;
      CPU_ZERO(&set);
      CPU_SET(static_cast<std::size_t>(spec.cpu), &set);
      const int err = pthread_setaffinity_np(self, sizeof(set), &set);
      if (err != 0) {
        const std::string r = "cannot pin to cpu " + std::to_string(spec.cpu) + ": " +
                              errnoText(err) + ", not pinned";
        appendReason(o, r);
        logFallback(spec.name, "cpu", r);
      }
    }
  }

  if (spec.policy != SchedPolicy::Other) {
    const int native = toNative(spec.policy);
    const int lo = sched_get_priority_min(native);
    const int hi = std::min(sched_get_priority_max(native), kMaxRtPriority);
    sched_param param{};
    param.sched_priority = std::clamp(spec.priority, lo, hi);
    const int err = pthread_setschedparam(self, native, &param);
    if (err != 0) {
      const std::string r = std::string(toString(spec.policy)) + " priority " +
                            std::to_string(param.sched_priority) +
                            " not permitted: " + errnoText(err) + ", running SCHED_OTHER";
      appendReason(o, r);
      logFallback(spec.name, "sched", r);
    } else if (param.sched_priority != spec.priority) {
      appendReason(o, "priority " + std::to_string(spec.priority) + " clamped to " +
                          std::to_string(param.sched_priority));
    }
  }

  // Read back what the kernel says (this is what the outcome reports).
  int policy = SCHED_OTHER;
  sched_param param{};
  if (pthread_getschedparam(self, &policy, &param) == 0) {
    o.policy = fromNative(policy);
    o.priority = o.policy == SchedPolicy::Other ? 0 : param.sched_priority;
  }
  cpu_set_t set;
  CPU_ZERO(&set);
  o.cpu = -1;
  if (pthread_getaffinity_np(self, sizeof(set), &set) == 0 && CPU_COUNT(&set) == 1) {
    for (int c = 0; c < CPU_SETSIZE; ++c) {
      if (CPU_ISSET(static_cast<std::size_t>(c), &set)) {
        o.cpu = c;
        break;
      }
    }
  }
  pthread_attr_t attr;
  if (pthread_getattr_np(self, &attr) == 0) {
    std::size_t size = 0;
    if (pthread_attr_getstacksize(&attr, &size) == 0) {
      o.stack_bytes = size;
    }
    pthread_attr_destroy(&attr);
  }
}

// Bounded 16 KB frames, recursively: no huge single frame whatever the prefault size. The use
// of buf after the call prevents a tail call, so every level keeps its own frame.
[[gnu::noinline]] void prefaultStack(std::size_t remaining) {
  constexpr std::size_t kChunk = 16 * kKiB;
  volatile unsigned char buf[kChunk];
  for (std::size_t i = 0; i < kChunk; i += 4096) {
    buf[i] = 0;
  }
  if (remaining > kChunk) {
    prefaultStack(remaining - kChunk);
  }
  buf[0] = buf[0];
}

struct StartBlock {
  ThreadSpec spec;
  std::function<void()> body;
  ThreadOutcome outcome;
  std::mutex mutex;
  std::condition_variable cv;
  bool applied = false;
};

void* threadMain(void* arg) {
  // The creator keeps the StartBlock alive until `applied`; after that only `body` is used,
  // which we move out first.
  auto* block = static_cast<StartBlock*>(arg);
  applySelf(block->spec, block->outcome);
  std::function<void()> body = std::move(block->body);
  {
    const std::lock_guard<std::mutex> lock(block->mutex);
    block->applied = true;
    block->cv.notify_one();
  }
  body();
  return nullptr;
}

}  // namespace

const char* toString(SchedPolicy p) {
  switch (p) {
    case SchedPolicy::Fifo:
      return "SCHED_FIFO";
    case SchedPolicy::Rr:
      return "SCHED_RR";
    case SchedPolicy::Other:
      break;
  }
  return "SCHED_OTHER";
}

ThreadTable ThreadTable::unpinned() {
  ThreadTable t;
  t.set({"source", -1, SchedPolicy::Other, 0, 256 * kKiB});
  t.set({"photometric", -1, SchedPolicy::Other, 0, 256 * kKiB});
  t.set({"tracking", -1, SchedPolicy::Other, 0, 1024 * kKiB});
  t.set({"mapping", -1, SchedPolicy::Other, 0, 4 * kKiB * kKiB});
  t.set({"loop", -1, SchedPolicy::Other, 0, 4 * kKiB * kKiB});
  return t;
}

ThreadTable ThreadTable::forCores(int cores) {
  ThreadTable t = unpinned();
  if (cores <= 1) {
    for (const char* n : {"source", "photometric", "tracking", "mapping", "loop"}) {
      ThreadSpec s = t.find(n);
      s.cpu = 0;
      t.set(s);
    }
    return t;
  }
  // Why these numbers: the source must return camera buffers promptly (highest), the frame path
  // (photometric, tracking) is real-time but below it; mapping and loop closure are throughput
  // work that must never delay a frame, so they stay SCHED_OTHER.
  if (cores < 4) {
    t.set({"source", 0, SchedPolicy::Fifo, 40, 256 * kKiB});
    t.set({"photometric", 0, SchedPolicy::Fifo, 30, 256 * kKiB});
    t.set({"tracking", 1, SchedPolicy::Fifo, 30, 1024 * kKiB});
    t.set({"mapping", 1, SchedPolicy::Other, 0, 4 * kKiB * kKiB});
    t.set({"loop", 0, SchedPolicy::Other, 0, 4 * kKiB * kKiB});
    return t;
  }
  t.set({"source", 1, SchedPolicy::Fifo, 40, 256 * kKiB});
  t.set({"photometric", 1, SchedPolicy::Fifo, 30, 256 * kKiB});
  t.set({"tracking", 2, SchedPolicy::Fifo, 30, 1024 * kKiB});
  t.set({"mapping", 3, SchedPolicy::Other, 0, 4 * kKiB * kKiB});
  t.set({"loop", 3, SchedPolicy::Other, 0, 4 * kKiB * kKiB});
  return t;
}

void ThreadTable::set(ThreadSpec spec) {
  for (auto& s : specs_) {
    if (s.name == spec.name) {
      s = std::move(spec);
      return;
    }
  }
  specs_.push_back(std::move(spec));
}

ThreadSpec ThreadTable::find(const std::string& name) const {
  for (const auto& s : specs_) {
    if (s.name == name) {
      return s;
    }
  }
  ThreadSpec s;
  s.name = name;
  return s;
}

ThreadHandle::ThreadHandle(ThreadHandle&& o) noexcept
    : thread_(o.thread_), joinable_(std::exchange(o.joinable_, false)) {}

ThreadHandle& ThreadHandle::operator=(ThreadHandle&& o) noexcept {
  if (this != &o) {
    join();
    thread_ = o.thread_;
    joinable_ = std::exchange(o.joinable_, false);
  }
  return *this;
}

ThreadHandle::~ThreadHandle() {
  join();
}

void ThreadHandle::join() {
  if (joinable_) {
    pthread_join(thread_, nullptr);
    joinable_ = false;
  }
}

Result<ThreadHandle> startThread(const ThreadSpec& spec, std::function<void()> body,
                                 ThreadOutcome* outcome) {
  auto block = std::make_unique<StartBlock>();
  block->spec = spec;
  block->body = std::move(body);
  block->outcome.requested = spec;

  pthread_attr_t attr;
  pthread_attr_init(&attr);
  std::size_t stack = std::max(spec.stack_bytes, kMinStack);
  stack = (stack + 4095) & ~std::size_t{4095};
  if (stack != spec.stack_bytes) {
    appendReason(block->outcome, "stack rounded to " + std::to_string(stack) + " bytes");
  }
  int err = pthread_attr_setstacksize(&attr, stack);
  if (err != 0) {
    appendReason(block->outcome, "stack size " + std::to_string(stack) +
                                     " rejected: " + errnoText(err) + ", default stack");
    pthread_attr_destroy(&attr);
    pthread_attr_init(&attr);
  }
  ThreadHandle handle;
  err = pthread_create(&handle.thread_, &attr, &threadMain, block.get());
  pthread_attr_destroy(&attr);
  if (err != 0) {
    return makeError(ErrorKind::Internal,
                     "cannot start thread '" + spec.name + "': " + errnoText(err));
  }
  handle.joinable_ = true;
  {
    std::unique_lock<std::mutex> lock(block->mutex);
    block->cv.wait(lock, [&] { return block->applied; });
  }
  block->outcome.started = true;
  if (outcome != nullptr) {
    *outcome = block->outcome;
  }
  return handle;
}

MemoryLockStatus lockMemory(std::size_t prefault_stack_bytes) {
  MemoryLockStatus status;
#if defined(LUMASLAM_SANITIZER_BUILD)
  (void)prefault_stack_bytes;
  status.reason = "sanitizer build: shadow memory cannot be locked";
  spdlog::info("mlockall skipped: {}", status.reason);
  return status;
#else
  if (mlockall(MCL_CURRENT | MCL_FUTURE) != 0) {
    const int err = errno;
    status.reason = "mlockall not permitted: " + errnoText(err) +
                    " (needs CAP_IPC_LOCK or LimitMEMLOCK=infinity); pages may fault";
    spdlog::warn("{}", status.reason);
    return status;
  }
  status.locked = true;
  // Touch the stack we will run on so its pages are resident now, not at the first deep call.
  prefaultStack(prefault_stack_bytes);
  return status;
#endif
}

}  // namespace lumaslam::pipeline
