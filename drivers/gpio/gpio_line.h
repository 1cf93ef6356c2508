#pragma once
// One GPIO line through libgpiod's v1 API (Debian 12: libgpiod 1.6), requested as an output
// (the camera trigger) or for edge events (the camera's strobe / exposure-active output).
// libgpiod is the only place its types appear: callers see LineSpec, EdgeEvent and Result.
//
// Line selection (docs/CAMERAS.md "Trigger wiring"):
//   chip  ""            the line is found by name on any chip (gpiod_line_find)
//         "gpiochip2", "/dev/gpiochip2", "2", or a chip label ("gpio-sim.0-node0", "pl061")
//   line  "17"          an offset on that chip (needs a chip)
//         "cam-trigger" a line name (gpio-line-names in the device tree, gpio-sim's `name`)
// Edge time stamps are the kernel's (CLOCK_MONOTONIC since Linux 5.7 for the v1 ABI too), the
// clock of V4L2 buffer time stamps, so edges and frames compare directly.
//
// Thread-safety: thread-bound; one thread uses a line at a time (the owner hands it to the
// trigger or strobe thread after opening it). set() and waitEvents() do not allocate.

#include <cstdint>
#include <span>
#include <string>

#include "core/error.h"

struct gpiod_chip;
struct gpiod_line;

namespace lumaslam::drivers::gpio {

struct LineSpec {
  std::string chip;  // "" = search every chip for the line name
  std::string line;  // offset or name
  bool active_low = false;
};

enum class EdgeKind { Rising, Falling };

struct EdgeEvent {
  std::int64_t t_ns = 0;  // kernel time stamp, CLOCK_MONOTONIC
  bool rising = true;
};

class GpioLine {
 public:
  GpioLine() = default;
  GpioLine(const GpioLine&) = delete;
  GpioLine& operator=(const GpioLine&) = delete;
  GpioLine(GpioLine&& other) noexcept;
  GpioLine& operator=(GpioLine&& other) noexcept;
  ~GpioLine();

  // Requests the line as an output at `initial` (logical value: active_low inverts it).
  static Result<GpioLine> openOutput(const LineSpec& spec, const char* consumer, int initial);
  // Requests the line for events on `edge`.
  static Result<GpioLine> openEvents(const LineSpec& spec, const char* consumer, EdgeKind edge);

  [[nodiscard]] bool isOpen() const { return line_ != nullptr; }
  // "gpiochip1 [gpio-sim.0-node0] line 0 'cam-trigger-out'"
  [[nodiscard]] const std::string& description() const { return description_; }

  // Output lines: set the logical value (0/1).
  Result<void> set(int value);
  // Current logical value (output or input).
  Result<int> get();
  // Events: waits up to timeout_ns for edges and reads those pending into `out`. Returns how
  // many were read (0: timed out).
  Result<int> waitEvents(std::int64_t timeout_ns, std::span<EdgeEvent> out);

  void close();

 private:
  static Result<GpioLine> find(const LineSpec& spec);
  // find() + gpiod_line_request of `type` (GPIOD_LINE_REQUEST_*); `what` names it in errors.
  static Result<GpioLine> request(const LineSpec& spec, const char* consumer, int type, int initial,
                                  const char* what);

  gpiod_chip* chip_ = nullptr;
  gpiod_line* line_ = nullptr;
  std::string description_;
};

}  // namespace lumaslam::drivers::gpio
