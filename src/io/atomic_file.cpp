#include "io/atomic_file.h"

#include <array>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <fcntl.h>
#include <streambuf>
#include <sys/stat.h>
#include <unistd.h>

#include "io/text_util.h"

namespace lumaslam::io {

namespace {

std::string errnoText(int err) {
  return detail::errnoMessage(err);
}

// A path that cannot be created is the caller's configuration (--out DIR) at fault; anything
// later (EIO, ENOSPC, ...) is the storage device failing.
tl::unexpected<Error> openError(int err, std::string message) {
  const bool usage = err == ENOENT || err == ENOTDIR || err == EACCES || err == EROFS ||
                     err == EISDIR || err == ENAMETOOLONG;
  return makeError(usage ? ErrorKind::Usage : ErrorKind::Device, std::move(message));
}
tl::unexpected<Error> writeError(std::string message) {
  return makeError(ErrorKind::Device, std::move(message));
}

std::string directoryOf(const std::string& path) {
  const std::size_t slash = path.rfind('/');
  if (slash == std::string::npos) {
    return ".";
  }
  if (slash == 0) {
    return "/";
  }
  return path.substr(0, slash);
}

// write(2) until everything is written or an error other than EINTR occurs; returns errno or 0.
int writeAll(int fd, const char* data, std::size_t size) {
  while (size > 0) {
    const ssize_t n = ::write(fd, data, size);
    if (n < 0) {
      if (errno == EINTR) {
        continue;
      }
      return errno;
    }
    data += n;
    size -= static_cast<std::size_t>(n);
  }
  return 0;
}

// A std::streambuf over a file descriptor with a fixed buffer, so that stream() can be an
// ordinary std::ostream while we keep the fd for fsync (std::ofstream hides it).
class FdStreamBuf : public std::streambuf {
 public:
  explicit FdStreamBuf(int fd) : fd_(fd) { setp(buf_.data(), buf_.data() + buf_.size()); }
  [[nodiscard]] int error() const { return error_; }

 protected:
  int_type overflow(int_type ch) override {
    if (flushBuffer() != 0) {
      return traits_type::eof();
    }
    if (!traits_type::eq_int_type(ch, traits_type::eof())) {
      *pptr() = traits_type::to_char_type(ch);
      pbump(1);
    }
    return traits_type::not_eof(ch);
  }
  std::streamsize xsputn(const char* s, std::streamsize n) override {
    if (n > static_cast<std::streamsize>(epptr() - pptr())) {
      if (flushBuffer() != 0) {
        return 0;
      }
      if (n >= static_cast<std::streamsize>(buf_.size())) {
        const int err = writeAll(fd_, s, static_cast<std::size_t>(n));
        if (err != 0) {
          error_ = err;
          return 0;
        }
        return n;
      }
    }
    std::memcpy(pptr(), s, static_cast<std::size_t>(n));
    pbump(static_cast<int>(n));
    return n;
  }
  int sync() override { return flushBuffer() == 0 ? 0 : -1; }

 private:
  int flushBuffer() {
    const std::size_t n = static_cast<std::size_t>(pptr() - pbase());
    if (n > 0 && error_ == 0) {
      error_ = writeAll(fd_, pbase(), n);
    }
    setp(buf_.data(), buf_.data() + buf_.size());
    return error_;
  }

  int fd_;
  int error_ = 0;
  std::array<char, std::size_t{64} * 1024> buf_{};
};

}  // namespace

struct AtomicFileWriter::Impl {
  std::string path;
  std::string temp_path;
  int fd = -1;
  bool committed = false;
  FdStreamBuf buf;
  std::ostream os;

  Impl(std::string p, std::string t, int f)
      : path(std::move(p)), temp_path(std::move(t)), fd(f), buf(f), os(&buf) {}
  Impl(const Impl&) = delete;
  Impl& operator=(const Impl&) = delete;
  Impl(Impl&&) = delete;
  Impl& operator=(Impl&&) = delete;
  ~Impl() {
    if (fd >= 0) {
      ::close(fd);
    }
    if (!committed) {
      ::unlink(temp_path.c_str());
    }
  }
};

Result<AtomicFileWriter> AtomicFileWriter::open(const std::string& path) {
  if (path.empty() || path.back() == '/') {
    return usageError("'" + path + "': not a file path");
  }
  std::string temp = path + ".tmp." + std::to_string(::getpid());
  const int fd = ::open(temp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) {
    const int err = errno;
    return openError(err, path + ": cannot create temp file " + temp + ": " + errnoText(err));
  }
  return AtomicFileWriter(std::make_unique<Impl>(path, std::move(temp), fd));
}

AtomicFileWriter::AtomicFileWriter(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
AtomicFileWriter::AtomicFileWriter(AtomicFileWriter&&) noexcept = default;
AtomicFileWriter& AtomicFileWriter::operator=(AtomicFileWriter&&) noexcept = default;
AtomicFileWriter::~AtomicFileWriter() = default;

std::ostream& AtomicFileWriter::stream() {
  return impl_->os;
}
const std::string& AtomicFileWriter::path() const {
  return impl_->path;
}
const std::string& AtomicFileWriter::tempPath() const {
  return impl_->temp_path;
}

Result<void> AtomicFileWriter::commit() {
  Impl& s = *impl_;
  if (s.committed || s.fd < 0) {
    return makeError(ErrorKind::Internal, s.path + ": AtomicFileWriter committed twice");
  }
  s.os.flush();
  if (s.buf.error() != 0) {
    return writeError(s.path + ": cannot write " + s.temp_path + ": " + errnoText(s.buf.error()));
  }
  if (!s.os) {
    return writeError(s.path + ": cannot write " + s.temp_path + ": stream error");
  }
  if (::fsync(s.fd) != 0) {
    return writeError(s.path + ": fsync of " + s.temp_path + " failed: " + errnoText(errno));
  }
  const int fd = s.fd;
  s.fd = -1;
  if (::close(fd) != 0) {
    return writeError(s.path + ": close of " + s.temp_path + " failed: " + errnoText(errno));
  }
  if (::rename(s.temp_path.c_str(), s.path.c_str()) != 0) {
    return writeError(s.path + ": cannot rename " + s.temp_path + " over it: " + errnoText(errno));
  }
  s.committed = true;
  // Make the rename itself durable. Some file systems refuse fsync on a directory (EINVAL):
  // the data is already safe then, so only a real I/O error is reported.
  const std::string dir = directoryOf(s.path);
  const int dfd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (dfd >= 0) {
    const int rc = ::fsync(dfd);
    const int err = errno;
    ::close(dfd);
    if (rc != 0 && err != EINVAL && err != EROFS) {
      return writeError(s.path + ": fsync of directory " + dir + " failed: " + errnoText(err));
    }
  }
  return ok();
}

Result<void> writeFileAtomic(const std::string& path, std::string_view bytes) {
  auto w = AtomicFileWriter::open(path);
  if (!w) {
    return tl::unexpected(w.error());
  }
  w->write(bytes);
  return w->commit();
}

}  // namespace lumaslam::io
