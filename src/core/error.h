#pragma once
// Error values instead of exceptions (libcamera's habit): every fallible function returns
// Result<T>. The kind maps one-to-one onto the process exit codes of DESIGN.md §8.
//
// Thread-safety: plain values, reentrant.

#include <string>
#include <utility>

#include <tl/expected.hpp>

namespace lumaslam {

enum class ErrorKind {
  Usage = 2,   // bad command line or configuration
  Input = 3,   // unreadable / malformed input data (dataset, calibration file, trajectory)
  Device = 4,  // camera, GPIO or other device failure
  Internal = 1,
};

struct Error {
  ErrorKind kind = ErrorKind::Internal;
  // One line: names the file (and line) or device and says what is wrong.
  std::string message;
};

template <typename T>
using Result = tl::expected<T, Error>;

// Result<void> success value: `return ok();`
inline Result<void> ok() {
  return {};
}

inline tl::unexpected<Error> makeError(ErrorKind kind, std::string message) {
  return tl::unexpected<Error>(Error{kind, std::move(message)});
}
inline tl::unexpected<Error> inputError(std::string message) {
  return makeError(ErrorKind::Input, std::move(message));
}
inline tl::unexpected<Error> usageError(std::string message) {
  return makeError(ErrorKind::Usage, std::move(message));
}
inline tl::unexpected<Error> deviceError(std::string message) {
  return makeError(ErrorKind::Device, std::move(message));
}

inline int exitCode(const Error& e) {
  return static_cast<int>(e.kind);
}

}  // namespace lumaslam
