#pragma once
// A datagram socket standing in for systemd's NOTIFY_SOCKET: what a Type=notify service
// sends, as systemd would receive it. Sets NOTIFY_SOCKET (and WATCHDOG_USEC) in this process's
// environment while it lives, so the code under test, or a child spawned with `environ`, finds
// it. Shared by the unit and integration tests.
#include <array>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

#include <gtest/gtest.h>

namespace lumaslam::testing {

// setenv/unsetenv: called from the test's main thread while no other thread runs.
// NOLINTBEGIN(concurrency-mt-unsafe)

// A datagram socket standing in for systemd's NOTIFY_SOCKET; sets the environment for the
// process while it lives.
class FakeSystemd {
 public:
  // watchdog_usec null: no watchdog. watchdog_pid 0: WATCHDOG_PID unset (any process may take
  // the watchdog, as for a child the test spawns); otherwise set to that pid.
  explicit FakeSystemd(const char* watchdog_usec, pid_t watchdog_pid = ::getpid()) {
    path_ =
        (std::filesystem::temp_directory_path() / ("lumaslam_notify_" + std::to_string(::getpid())))
            .string();
    ::unlink(path_.c_str());
    fd_ = ::socket(AF_UNIX, SOCK_DGRAM | SOCK_CLOEXEC, 0);
    sockaddr_un addr{};
    addr.sun_family = AF_UNIX;
    path_.copy(addr.sun_path, sizeof(addr.sun_path) - 1);
    EXPECT_EQ(::bind(fd_, reinterpret_cast<sockaddr*>(&addr), sizeof(addr)), 0);
    timeval tv{0, 200000};
    ::setsockopt(fd_, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof(tv));
    ::setenv("NOTIFY_SOCKET", path_.c_str(), 1);
    if (watchdog_usec != nullptr) {
      ::setenv("WATCHDOG_USEC", watchdog_usec, 1);
      if (watchdog_pid != 0) {
        ::setenv("WATCHDOG_PID", std::to_string(watchdog_pid).c_str(), 1);
      } else {
        ::unsetenv("WATCHDOG_PID");
      }
    } else {
      ::unsetenv("WATCHDOG_USEC");
      ::unsetenv("WATCHDOG_PID");
    }
  }
  FakeSystemd(const FakeSystemd&) = delete;
  FakeSystemd& operator=(const FakeSystemd&) = delete;
  FakeSystemd(FakeSystemd&&) = delete;
  FakeSystemd& operator=(FakeSystemd&&) = delete;
  ~FakeSystemd() {
    ::unsetenv("NOTIFY_SOCKET");
    ::unsetenv("WATCHDOG_USEC");
    ::unsetenv("WATCHDOG_PID");
    ::close(fd_);
    ::unlink(path_.c_str());
  }
  // The next message, or "" after 200 ms.
  std::string receive() {
    std::array<char, 512> buf{};
    const ssize_t n = ::recv(fd_, buf.data(), buf.size(), 0);
    return n > 0 ? std::string(buf.data(), static_cast<std::size_t>(n)) : std::string();
  }

 private:
  std::string path_;
  int fd_ = -1;
};

// NOLINTEND(concurrency-mt-unsafe)

}  // namespace lumaslam::testing
