// Thread table: the recorded outcome must match what the kernel reports inside the thread,
// whether or not this process may use SCHED_FIFO or the requested CPU (root in CI may).
#include "pipeline/thread_table.h"

#include <atomic>
#include <cstring>
#include <pthread.h>
#include <sched.h>
#include <string>
#include <sys/mman.h>
#include <unistd.h>

#include <gtest/gtest.h>

namespace lumaslam::pipeline {
namespace {

struct Observed {
  int policy = -1;
  int priority = -1;
  int cpu = -2;  // the single CPU, -1 if several
  std::string name;
};

Observed observeSelf() {
  Observed o;
  sched_param p{};
  pthread_getschedparam(pthread_self(), &o.policy, &p);
  o.priority = p.sched_priority;
  cpu_set_t set;
  CPU_ZERO(&set);
  sched_getaffinity(0, sizeof(set), &set);
  o.cpu = -1;
  if (CPU_COUNT(&set) == 1) {
    for (int c = 0; c < CPU_SETSIZE; ++c) {
      if (CPU_ISSET(static_cast<std::size_t>(c), &set)) {
        o.cpu = c;
      }
    }
  }
  char name[16] = {};
  pthread_getname_np(pthread_self(), name, sizeof(name));
  o.name = name;
  return o;
}

int nativePolicy(SchedPolicy p) {
  return p == SchedPolicy::Fifo ? SCHED_FIFO : (p == SchedPolicy::Rr ? SCHED_RR : SCHED_OTHER);
}

Observed runWith(const ThreadSpec& spec, ThreadOutcome& outcome) {
  Observed seen;
  auto t = startThread(
      spec, [&seen] { seen = observeSelf(); }, &outcome);
  EXPECT_TRUE(t.has_value());
  if (t) {
    t->join();
  }
  return seen;
}

void expectOutcomeMatches(const ThreadOutcome& o, const Observed& seen) {
  EXPECT_TRUE(o.started);
  EXPECT_EQ(nativePolicy(o.policy), seen.policy);
  if (o.policy != SchedPolicy::Other) {
    EXPECT_EQ(o.priority, seen.priority);
  }
  EXPECT_EQ(o.cpu, seen.cpu);
}

int firstAllowedCpu() {
  cpu_set_t set;
  CPU_ZERO(&set);
  sched_getaffinity(0, sizeof(set), &set);
  for (int c = 0; c < CPU_SETSIZE; ++c) {
    if (CPU_ISSET(static_cast<std::size_t>(c), &set)) {
      return c;
    }
  }
  return 0;
}

TEST(ThreadTable, FifoRequestFallsBackOrIsApplied) {
  ThreadOutcome o;
  const Observed seen =
      runWith({"fifo-test", -1, SchedPolicy::Fifo, 10, std::size_t{256} * 1024}, o);
  expectOutcomeMatches(o, seen);
  if (o.policy == SchedPolicy::Fifo) {
    EXPECT_EQ(seen.priority, 10);
  } else {
    EXPECT_TRUE(o.fell_back);
    EXPECT_NE(o.reason.find("not permitted"), std::string::npos) << o.reason;
  }
}

TEST(ThreadTable, RealtimePriorityIsClampedBelow50) {
  ThreadOutcome o;
  const Observed seen = runWith({"rr-test", -1, SchedPolicy::Rr, 90, std::size_t{256} * 1024}, o);
  expectOutcomeMatches(o, seen);
  EXPECT_TRUE(o.fell_back);  // either clamped or not permitted
  if (o.policy == SchedPolicy::Rr) {
    EXPECT_EQ(seen.priority, kMaxRtPriority);
  }
}

TEST(ThreadTable, NonexistentCpuFallsBackUnpinned) {
  for (const int cpu : {CPU_SETSIZE - 1, CPU_SETSIZE + 5}) {
    ThreadOutcome o;
    const Observed seen =
        runWith({"cpu-test", cpu, SchedPolicy::Other, 0, std::size_t{256} * 1024}, o);
    expectOutcomeMatches(o, seen);
    EXPECT_TRUE(o.fell_back);
    EXPECT_NE(o.reason.find("cpu"), std::string::npos) << o.reason;
    EXPECT_NE(o.cpu, cpu);
  }
}

TEST(ThreadTable, PinsToAnAllowedCpuAndNamesTheThread) {
  const int cpu = firstAllowedCpu();
  ThreadOutcome o;
  const Observed seen =
      runWith({"a-very-long-thread-name", cpu, SchedPolicy::Other, 0, std::size_t{300} * 1024}, o);
  expectOutcomeMatches(o, seen);
  EXPECT_EQ(seen.name, "a-very-long-thr");  // 15 characters
  EXPECT_EQ(o.cpu, cpu);
  EXPECT_GE(o.stack_bytes, 300U * 1024U);
}

TEST(ThreadTable, BoardDefaults) {
  for (const int cores : {1, 2, 4, 8}) {
    const ThreadTable t = ThreadTable::forCores(cores);
    for (const char* n : {"source", "photometric", "tracking", "mapping", "loop"}) {
      const ThreadSpec s = t.find(n);
      EXPECT_EQ(s.name, n);
      EXPECT_LT(s.cpu, cores);
      EXPECT_LT(s.priority, 50);
      EXPECT_GE(s.stack_bytes, 256U * 1024U);
    }
    EXPECT_EQ(t.find("mapping").policy, SchedPolicy::Other);
  }
  EXPECT_EQ(ThreadTable::forCores(4).find("source").cpu, 1);  // cpu 0 left to the OS
  const ThreadSpec unknown = ThreadTable::unpinned().find("nope");
  EXPECT_EQ(unknown.cpu, -1);
  EXPECT_EQ(unknown.policy, SchedPolicy::Other);
}

TEST(ThreadTable, LockMemoryReportsItsOutcome) {
#if defined(LUMASLAM_SANITIZER_BUILD)
  const MemoryLockStatus st = lockMemory();
  EXPECT_FALSE(st.locked);
  EXPECT_FALSE(st.reason.empty());
#else
  const MemoryLockStatus st = lockMemory(std::size_t{64} * 1024);
  if (st.locked) {
    EXPECT_TRUE(st.reason.empty());
    EXPECT_EQ(munlockall(), 0);  // the test process should not stay locked
  } else {
    EXPECT_NE(st.reason.find("mlockall"), std::string::npos) << st.reason;
  }
#endif
}

}  // namespace
}  // namespace lumaslam::pipeline
