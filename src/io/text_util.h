#pragma once
// Small text helpers shared by the readers of this module (not part of the public API).
//
// Every reader works on the whole file in memory, split into numbered lines, so an error can
// always name "file:line". Numbers are parsed with std::from_chars: locale-independent and
// strict (the whole token must be a number).
//
// Thread-safety: free functions, reentrant.

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "core/error.h"

namespace lumaslam::io::detail {

struct TextLine {
  int number = 0;         // 1-based line number in the file
  std::string_view text;  // without the line terminator ("\n" or "\r\n")
};

// strerror() text for an errno value, thread-safe (std::strerror is not).
std::string errnoMessage(int err);

// Reads a whole file; the error names the path and strerror.
Result<std::string> readTextFile(const std::string& path);

// Splits text into lines (keeps empty lines so that numbering matches the file).
std::vector<TextLine> splitLines(std::string_view text);

// Strips leading/trailing spaces, tabs and '\r'.
std::string_view trim(std::string_view s);

// True for a line that is empty or whose first non-blank character is '#'.
bool isBlankOrComment(std::string_view line);

// Splits on runs of blanks (spaces, tabs).
std::vector<std::string_view> splitWhitespace(std::string_view s);
// Splits on `sep` and trims every field ("a, b" -> {"a", "b"}).
std::vector<std::string_view> splitFields(std::string_view s, char sep);

// Strict number parsing: the whole token must be consumed; a leading '+' is accepted.
bool parseDouble(std::string_view s, double& out);
bool parseInt64(std::string_view s, std::int64_t& out);
bool parseInt(std::string_view s, int& out);

// Decimal seconds ("1403715273.262142976", "12", "1.037359e-01") to integer nanoseconds. Plain
// decimal notation is converted exactly (a double has only ~16 significant digits, which is not
// enough for nanoseconds since 1970); scientific notation goes through a double.
bool parseSecondsToNs(std::string_view s, std::int64_t& ns);

// Nanoseconds to decimal seconds with exactly 9 fractional digits ("1403715273.262142976").
std::string formatNsAsSeconds(std::int64_t ns);

// Shortest decimal that reads back to the same double (std::to_chars).
std::string formatDouble(double v);
void appendDouble(std::string& out, double v);

// Shortens a token for an error message so that a garbage line does not flood the log.
std::string quoteToken(std::string_view s);

}  // namespace lumaslam::io::detail
