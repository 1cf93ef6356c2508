#include "io/text_util.h"

#include <array>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstring>
#include <fstream>
#include <limits>
#include <sstream>
#include <system_error>

namespace lumaslam::io::detail {

std::string errnoMessage(int err) {
  return std::generic_category().message(err);
}

Result<std::string> readTextFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    return inputError(path + ": cannot open: " + errnoMessage(errno));
  }
  std::ostringstream ss;
  ss << in.rdbuf();
  if (in.bad()) {
    return inputError(path + ": read error: " + errnoMessage(errno));
  }
  return std::move(ss).str();
}

std::vector<TextLine> splitLines(std::string_view text) {
  std::vector<TextLine> lines;
  int number = 1;
  std::size_t start = 0;
  while (start < text.size()) {
    std::size_t end = text.find('\n', start);
    if (end == std::string_view::npos) {
      end = text.size();
    }
    std::string_view line = text.substr(start, end - start);
    if (!line.empty() && line.back() == '\r') {
      line.remove_suffix(1);
    }
    lines.push_back({number, line});
    ++number;
    start = end + 1;
  }
  return lines;
}

namespace {
bool isBlank(char c) {
  return c == ' ' || c == '\t' || c == '\r' || c == '\v' || c == '\f';
}
}  // namespace

std::string_view trim(std::string_view s) {
  while (!s.empty() && isBlank(s.front())) {
    s.remove_prefix(1);
  }
  while (!s.empty() && isBlank(s.back())) {
    s.remove_suffix(1);
  }
  return s;
}

bool isBlankOrComment(std::string_view line) {
  const std::string_view t = trim(line);
  return t.empty() || t.front() == '#';
}

std::vector<std::string_view> splitWhitespace(std::string_view s) {
  std::vector<std::string_view> out;
  std::size_t i = 0;
  while (i < s.size()) {
    while (i < s.size() && isBlank(s[i])) {
      ++i;
    }
    const std::size_t start = i;
    while (i < s.size() && !isBlank(s[i])) {
      ++i;
    }
    if (i > start) {
      out.push_back(s.substr(start, i - start));
    }
  }
  return out;
}

std::vector<std::string_view> splitFields(std::string_view s, char sep) {
  std::vector<std::string_view> out;
  std::size_t start = 0;
  while (true) {
    const std::size_t end = s.find(sep, start);
    if (end == std::string_view::npos) {
      out.push_back(trim(s.substr(start)));
      break;
    }
    out.push_back(trim(s.substr(start, end - start)));
    start = end + 1;
  }
  return out;
}

namespace {
template <typename T>
bool parseWith(std::string_view s, T& out) {
  if (!s.empty() && s.front() == '+') {
    s.remove_prefix(1);
  }
  if (s.empty()) {
    return false;
  }
  const char* end = s.data() + s.size();
  const auto [ptr, ec] = std::from_chars(s.data(), end, out);
  return ec == std::errc() && ptr == end;
}
}  // namespace

bool parseDouble(std::string_view s, double& out) {
  return parseWith(s, out);
}
bool parseInt64(std::string_view s, std::int64_t& out) {
  return parseWith(s, out);
}
bool parseInt(std::string_view s, int& out) {
  return parseWith(s, out);
}

bool parseSecondsToNs(std::string_view s, std::int64_t& ns) {
  if (s.find_first_of("eEnNiI") != std::string_view::npos) {
    double v = 0.0;
    if (!parseDouble(s, v) || !std::isfinite(v) || std::fabs(v) > 9.2e9) {
      return false;
    }
    ns = std::llround(v * 1e9);
    return true;
  }
  bool negative = false;
  if (!s.empty() && (s.front() == '-' || s.front() == '+')) {
    negative = s.front() == '-';
    s.remove_prefix(1);
  }
  const std::size_t dot = s.find('.');
  const std::string_view int_part = s.substr(0, dot);
  const std::string_view frac_part =
      dot == std::string_view::npos ? std::string_view() : s.substr(dot + 1);
  if (int_part.empty() && frac_part.empty()) {
    return false;
  }
  std::int64_t seconds = 0;
  for (const char c : int_part) {
    if (c < '0' || c > '9') {
      return false;
    }
    seconds = seconds * 10 + (c - '0');
    if (seconds > 9'000'000'000LL) {  // int64 nanoseconds end in the year 2262
      return false;
    }
  }
  std::int64_t frac_ns = 0;
  int digits = 0;
  bool round_up = false;
  for (const char c : frac_part) {
    if (c < '0' || c > '9') {
      return false;
    }
    if (digits < 9) {
      frac_ns = frac_ns * 10 + (c - '0');
    } else if (digits == 9) {
      round_up = c >= '5';
    }
    ++digits;
  }
  for (int d = digits; d < 9; ++d) {
    frac_ns *= 10;
  }
  std::int64_t total = seconds * 1'000'000'000LL + frac_ns + (round_up ? 1 : 0);
  ns = negative ? -total : total;
  return true;
}

std::string formatNsAsSeconds(std::int64_t ns) {
  const bool negative = ns < 0;
  // Work on the magnitude as unsigned so that INT64_MIN does not overflow.
  const std::uint64_t mag =
      negative ? static_cast<std::uint64_t>(-(ns + 1)) + 1U : static_cast<std::uint64_t>(ns);
  const std::string frac = std::to_string(mag % 1'000'000'000U);
  std::string out = negative ? "-" : "";
  out += std::to_string(mag / 1'000'000'000U);
  out += '.';
  out.append(9 - frac.size(), '0');
  out += frac;
  return out;
}

void appendDouble(std::string& out, double v) {
  std::array<char, 32> buf{};
  const auto [ptr, ec] = std::to_chars(buf.data(), buf.data() + buf.size(), v);
  if (ec != std::errc()) {
    out += "nan";
    return;
  }
  out.append(buf.data(), ptr);
}

std::string formatDouble(double v) {
  std::string s;
  appendDouble(s, v);
  return s;
}

std::string quoteToken(std::string_view s) {
  constexpr std::size_t kMax = 40;
  std::string out = "'";
  if (s.size() > kMax) {
    out += s.substr(0, kMax);
    out += "...";
  } else {
    out += s;
  }
  out += "'";
  return out;
}

}  // namespace lumaslam::io::detail
