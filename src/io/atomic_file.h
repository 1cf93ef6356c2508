#pragma once
// Atomic file replacement: a reader (or a crash) sees either the old file or the whole new one,
// never a half-written file. Bytes go to `<path>.tmp.<pid>` in the same directory, which is
// fsync'd, renamed over `path` and then the directory is fsync'd so the rename is durable.
// Every writer of this module goes through here.
//
// Thread-safety: writeFileAtomic is reentrant (distinct paths); an AtomicFileWriter is
// thread-bound. Two processes writing the same path get distinct temp files; the last rename wins.

#include <memory>
#include <ostream>
#include <string>
#include <string_view>

#include "core/error.h"

namespace lumaslam::io {

// Writes `bytes` to `path` atomically. Errors name the path and strerror; their kind is Usage
// when the path cannot be created (missing directory, permissions) and Device when the storage
// fails afterwards (EIO, ENOSPC).
Result<void> writeFileAtomic(const std::string& path, std::string_view bytes);

// Streaming variant for large outputs (PLY maps, long trajectories):
//   auto w = AtomicFileWriter::open(path);  if (!w) return tl::unexpected(w.error());
//   w->stream() << ...;
//   return w->commit();
// If the writer is destroyed without a successful commit(), the temp file is removed and `path`
// is untouched.
class AtomicFileWriter {
 public:
  static Result<AtomicFileWriter> open(const std::string& path);

  AtomicFileWriter(AtomicFileWriter&&) noexcept;
  AtomicFileWriter& operator=(AtomicFileWriter&&) noexcept;
  AtomicFileWriter(const AtomicFileWriter&) = delete;
  AtomicFileWriter& operator=(const AtomicFileWriter&) = delete;
  ~AtomicFileWriter();

  // Buffered stream into the temp file. Write errors are remembered and reported by commit().
  std::ostream& stream();
  void write(std::string_view bytes) {
    stream().write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  }

  // Flushes, fsyncs, renames over the target and fsyncs the directory. Call once.
  Result<void> commit();

  [[nodiscard]] const std::string& path() const;
  [[nodiscard]] const std::string& tempPath() const;

 private:
  struct Impl;
  explicit AtomicFileWriter(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace lumaslam::io
