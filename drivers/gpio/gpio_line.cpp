#include "gpio/gpio_line.h"

#include <cerrno>
#include <charconv>
#include <ctime>
#include <gpiod.h>
#include <utility>

#include <fmt/format.h>

#include "common/errno_text.h"

namespace lumaslam::drivers::gpio {

namespace {

bool parseOffset(const std::string& s, unsigned int* out) {
  if (s.empty()) {
    return false;
  }
  const char* end = s.data() + s.size();
  const auto [p, ec] = std::from_chars(s.data(), end, *out);
  return ec == std::errc() && p == end;
}

std::string where(const LineSpec& spec) {
  return spec.chip.empty() ? fmt::format("gpio line '{}'", spec.line)
                           : fmt::format("gpio {}:{}", spec.chip, spec.line);
}

}  // namespace

GpioLine::GpioLine(GpioLine&& other) noexcept
    : chip_(std::exchange(other.chip_, nullptr)),
      line_(std::exchange(other.line_, nullptr)),
      description_(std::move(other.description_)) {}

GpioLine& GpioLine::operator=(GpioLine&& other) noexcept {
  if (this != &other) {
    close();
    chip_ = std::exchange(other.chip_, nullptr);
    line_ = std::exchange(other.line_, nullptr);
    description_ = std::move(other.description_);
  }
  return *this;
}

GpioLine::~GpioLine() {
  close();
}

void GpioLine::close() {
  if (line_ != nullptr) {
    gpiod_line_release(line_);
    line_ = nullptr;
  }
  if (chip_ != nullptr) {
    gpiod_chip_close(chip_);
    chip_ = nullptr;
  }
}

Result<GpioLine> GpioLine::find(const LineSpec& spec) {
  if (spec.line.empty()) {
    return usageError("trigger.line: give the GPIO line's offset or name");
  }
  GpioLine g;
  unsigned int offset = 0;
  const bool numeric = parseOffset(spec.line, &offset);
  if (spec.chip.empty()) {
    if (numeric) {
      return usageError(fmt::format(
          "trigger.line {}: an offset needs trigger.chip (a chip name, path, number or label)",
          spec.line));
    }
    errno = 0;
    g.line_ = gpiod_line_find(spec.line.c_str());
    if (g.line_ == nullptr) {
      const int e = errno;
      return deviceError(
          e == ENOENT || e == 0
              ? fmt::format("{}: no GPIO chip has a line of that name (gpioinfo lists them)",
                            where(spec))
              : fmt::format("{}: cannot search the GPIO chips: {}", where(spec), errText(e)));
    }
    g.chip_ = gpiod_line_get_chip(g.line_);
  } else {
    g.chip_ = gpiod_chip_open_lookup(spec.chip.c_str());
    if (g.chip_ == nullptr) {
      const int e = errno;
      return deviceError(
          fmt::format("{}: cannot open GPIO chip '{}' (by name, path, number or label): {}",
                      where(spec), spec.chip, e == ENOENT ? "no such chip" : errText(e)));
    }
    if (numeric) {
      if (offset >= gpiod_chip_num_lines(g.chip_)) {
        return deviceError(fmt::format("{}: chip {} has {} lines", where(spec),
                                       gpiod_chip_name(g.chip_), gpiod_chip_num_lines(g.chip_)));
      }
      g.line_ = gpiod_chip_get_line(g.chip_, offset);
    } else {
      errno = 0;
      g.line_ = gpiod_chip_find_line(g.chip_, spec.line.c_str());
    }
    if (g.line_ == nullptr) {
      const int e = errno;
      return deviceError(fmt::format("{}: no such line on {}{}", where(spec),
                                     gpiod_chip_name(g.chip_),
                                     e != 0 && e != ENOENT ? ": " + errText(e) : std::string()));
    }
  }
  const char* label = gpiod_chip_label(g.chip_);
  const char* name = gpiod_line_name(g.line_);
  g.description_ = fmt::format("{} [{}] line {}{}", gpiod_chip_name(g.chip_),
                               label != nullptr ? label : "", gpiod_line_offset(g.line_),
                               name != nullptr ? fmt::format(" '{}'", name) : std::string());
  if (gpiod_line_is_used(g.line_)) {
    const char* by = gpiod_line_consumer(g.line_);
    // The chip is closed with g; the line was never requested.
    auto msg = fmt::format("{}: {} is in use by '{}'", where(spec), g.description_,
                           by != nullptr ? by : "the kernel");
    g.line_ = nullptr;
    return deviceError(std::move(msg));
  }
  return g;
}

Result<GpioLine> GpioLine::request(const LineSpec& spec, const char* consumer, int type,
                                   int initial, const char* what) {
  auto g = find(spec);
  if (!g) {
    return g;
  }
  gpiod_line_request_config cfg{};
  cfg.consumer = consumer;
  cfg.request_type = type;
  cfg.flags = spec.active_low ? GPIOD_LINE_REQUEST_FLAG_ACTIVE_LOW : 0;
  if (gpiod_line_request(g->line_, &cfg, initial) != 0) {
    const int e = errno;
    g->line_ = nullptr;  // not ours: the chip is closed with g
    return deviceError(fmt::format("{}: cannot request {} {}: {}", where(spec), g->description_,
                                   what, errText(e)));
  }
  return g;
}

Result<GpioLine> GpioLine::openOutput(const LineSpec& spec, const char* consumer, int initial) {
  return request(spec, consumer, GPIOD_LINE_REQUEST_DIRECTION_OUTPUT, initial != 0 ? 1 : 0,
                 "as an output");
}

Result<GpioLine> GpioLine::openEvents(const LineSpec& spec, const char* consumer, EdgeKind edge) {
  return request(spec, consumer,
                 edge == EdgeKind::Rising ? GPIOD_LINE_REQUEST_EVENT_RISING_EDGE
                                          : GPIOD_LINE_REQUEST_EVENT_FALLING_EDGE,
                 0, "for edge events");
}

Result<void> GpioLine::set(int value) {
  if (line_ == nullptr) {
    return deviceError(fmt::format("{}: the line is not open", description_));
  }
  if (gpiod_line_set_value(line_, value != 0 ? 1 : 0) != 0) {
    const int e = errno;
    return deviceError(fmt::format("{}: setting the line failed: {}", description_, errText(e)));
  }
  return ok();
}

Result<int> GpioLine::get() {
  if (line_ == nullptr) {
    return deviceError(fmt::format("{}: the line is not open", description_));
  }
  const int v = gpiod_line_get_value(line_);
  if (v < 0) {
    const int e = errno;
    return deviceError(fmt::format("{}: reading the line failed: {}", description_, errText(e)));
  }
  return v;
}

Result<int> GpioLine::waitEvents(std::int64_t timeout_ns, std::span<EdgeEvent> out) {
  if (line_ == nullptr) {
    return deviceError(fmt::format("{}: the line is not open", description_));
  }
  timespec ts{};
  ts.tv_sec = static_cast<time_t>(timeout_ns / 1'000'000'000);
  ts.tv_nsec = static_cast<long>(timeout_ns % 1'000'000'000);  // NOLINT(google-runtime-int)
  const int w = gpiod_line_event_wait(line_, &ts);
  if (w < 0) {
    const int e = errno;
    if (e == EINTR) {
      return 0;
    }
    return deviceError(fmt::format("{}: waiting for edges failed: {}", description_, errText(e)));
  }
  if (w == 0 || out.empty()) {
    return 0;
  }
  constexpr unsigned int kBatch = 16;
  gpiod_line_event ev[kBatch];  // NOLINT(*-avoid-c-arrays): libgpiod's C interface
  const unsigned int want = out.size() < kBatch ? static_cast<unsigned int>(out.size()) : kBatch;
  const int n = gpiod_line_event_read_multiple(line_, ev, want);
  if (n < 0) {
    const int e = errno;
    return deviceError(fmt::format("{}: reading edges failed: {}", description_, errText(e)));
  }
  for (int i = 0; i < n; ++i) {
    out[static_cast<std::size_t>(i)] = {
        static_cast<std::int64_t>(ev[i].ts.tv_sec) * 1'000'000'000 + ev[i].ts.tv_nsec,
        ev[i].event_type == GPIOD_LINE_EVENT_RISING_EDGE};
  }
  return n;
}

}  // namespace lumaslam::drivers::gpio
