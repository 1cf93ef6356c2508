#pragma once
// The one thread table (DESIGN.md §2, PX4's WorkQueueManager habit): every pipeline thread's
// name, CPU, scheduling policy/priority and stack size come from here, so pinning and
// priorities are configuration rather than code scattered over modules.
//
// startThread() applies a spec and *reports what actually happened*. Why fall back instead of
// failing: SCHED_FIFO needs CAP_SYS_NICE or an RLIMIT_RTPRIO (systemd's LimitRTPRIO=), and a
// pinned CPU may not exist on a smaller board or inside a container's cpuset. The SLAM still
// works unpinned at SCHED_OTHER, just with more jitter, so the thread starts anyway, the reason
// is logged once (warn) and recorded in ThreadOutcome for stats.json.
//
// The new thread applies its own name/affinity/policy before running the body and then reads
// them back (pthread_getschedparam, pthread_getaffinity_np); the creator waits for that, so the
// returned outcome is the verified state and the body never runs with the wrong settings.
//
// Real-time priorities are clamped below 50 (PREEMPT_RT puts IRQ threads at 50).
//
// Thread-safety: ThreadTable is a plain value (reentrant). startThread() and lockMemory() are
// thread-safe; they allocate and log, so call them at start-up only.

#include <cstddef>
#include <functional>
#include <memory>
#include <pthread.h>
#include <string>
#include <vector>

#include "core/error.h"

namespace lumaslam::pipeline {

enum class SchedPolicy { Other, Fifo, Rr };
const char* toString(SchedPolicy p);

inline constexpr int kMaxRtPriority = 49;
inline constexpr std::size_t kKiB = 1024;

struct ThreadSpec {
  std::string name;  // pthread name, truncated to 15 characters
  int cpu = -1;      // -1: any CPU
  SchedPolicy policy = SchedPolicy::Other;
  int priority = 0;  // 1..49 for Fifo/Rr; ignored for Other
  std::size_t stack_bytes = 512 * kKiB;
};

// What startThread() actually achieved (read back from the kernel inside the thread).
struct ThreadOutcome {
  ThreadSpec requested;
  bool started = false;
  int cpu = -1;  // the single CPU it is pinned to, or -1 when not pinned
  SchedPolicy policy = SchedPolicy::Other;
  int priority = 0;
  std::size_t stack_bytes = 0;
  bool fell_back = false;  // some part of the request could not be applied
  std::string reason;      // why, empty when everything was applied
};

class ThreadTable {
 public:
  // Desktop/test default: every thread SCHED_OTHER on any CPU (nothing that needs privileges).
  static ThreadTable unpinned();
  // Board defaults: 2-core (cpu 0: source+photometric, cpu 1: tracking, mapping/loop shared) and
  // 4-core (cpu 0 left to the OS and IRQs). 1 core: everything on cpu 0. >4 uses the 4-core one.
  static ThreadTable forCores(int cores);

  void set(ThreadSpec spec);  // replaces an entry with the same name or adds it
  // The spec for `name`; a SCHED_OTHER any-CPU default when the table has no such entry.
  [[nodiscard]] ThreadSpec find(const std::string& name) const;
  [[nodiscard]] const std::vector<ThreadSpec>& specs() const { return specs_; }

 private:
  std::vector<ThreadSpec> specs_;
};

// A joinable thread started by startThread(). Movable, not copyable; joins in the destructor.
class ThreadHandle {
 public:
  ThreadHandle() = default;
  ThreadHandle(const ThreadHandle&) = delete;
  ThreadHandle& operator=(const ThreadHandle&) = delete;
  ThreadHandle(ThreadHandle&& o) noexcept;
  ThreadHandle& operator=(ThreadHandle&& o) noexcept;
  ~ThreadHandle();

  [[nodiscard]] bool joinable() const { return joinable_; }
  void join();
  [[nodiscard]] pthread_t native() const { return thread_; }

 private:
  friend Result<ThreadHandle> startThread(const ThreadSpec&, std::function<void()>, ThreadOutcome*);
  pthread_t thread_{};
  bool joinable_ = false;
};

// Starts `body` on a new thread configured by `spec`. Fails only if no thread could be created
// at all; settings that are not permitted fall back (see the header comment) and are described
// in *outcome (when non-null).
Result<ThreadHandle> startThread(const ThreadSpec& spec, std::function<void()> body,
                                 ThreadOutcome* outcome);

struct MemoryLockStatus {
  bool locked = false;
  std::string reason;  // why not, when !locked
};

// mlockall(MCL_CURRENT | MCL_FUTURE) and prefault `prefault_stack_bytes` of the calling
// thread's stack, so page faults do not stall the frame path. Falls back (logged once) when not
// permitted (RLIMIT_MEMLOCK / CAP_IPC_LOCK). Refuses in sanitizer builds, whose multi-terabyte
// shadow mappings cannot be locked.
MemoryLockStatus lockMemory(std::size_t prefault_stack_bytes = 256 * kKiB);

}  // namespace lumaslam::pipeline
