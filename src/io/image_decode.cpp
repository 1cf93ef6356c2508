#include "io/image_decode.h"

#include <algorithm>
#include <array>
#include <cctype>
#include <cerrno>
#include <cstring>
#include <fcntl.h>
#include <string_view>
#include <sys/stat.h>
#include <unistd.h>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "io/text_util.h"

namespace lumaslam::io::detail {

unsigned char* GreyDecoder::reserve(std::size_t n) {
  if (n > buffer_.size()) {
    buffer_.resize(n);  // grows during warm-up only: sequences have similar file sizes
  }
  return buffer_.data();
}

Result<void> GreyDecoder::readFile(const std::string& path) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) {
    return inputError(path + ": cannot open: " + errnoMessage(errno));
  }
  struct stat st {};
  if (::fstat(fd, &st) != 0 || !S_ISREG(st.st_mode)) {
    ::close(fd);
    return inputError(path + ": not a regular file");
  }
  const auto n = static_cast<std::size_t>(st.st_size);
  unsigned char* p = reserve(n);
  std::size_t got = 0;
  while (got < n) {
    const ssize_t r = ::read(fd, p + got, n - got);
    if (r < 0 && errno == EINTR) {
      continue;
    }
    if (r <= 0) {
      const int err = r < 0 ? errno : 0;
      ::close(fd);
      return inputError(path + ": read error: " + (r < 0 ? errnoMessage(err) : "file shrank"));
    }
    got += static_cast<std::size_t>(r);
  }
  ::close(fd);
  size_ = n;
  return ok();
}

namespace {

// Hands the caller's frame buffer to OpenCV as the decoder's output, so that pixels are decoded
// in place (no per-frame pixel allocation, no copy). The output Mat starts EMPTY with this
// allocator: every path on which imdecode() fails before decoding (unknown format, unreadable
// header) leaves it empty, which is how failure is detected. OpenCV 4.6's
// imdecode(buf, flags, dst) returns *dst even then, so its return value cannot be trusted.
// A request of another size or type (a 16-bit or wrongly sized image) gets ordinary memory from
// OpenCV's default allocator and is reported by the caller.
class FrameBufferAllocator final : public cv::MatAllocator {
 public:
  explicit FrameBufferAllocator(ImageView<std::uint8_t> dst) : dst_(dst) {}

  cv::UMatData* allocate(int dims, const int* sizes, int type, void* data, std::size_t* step,
                         cv::AccessFlag flags, cv::UMatUsageFlags usage) const override {
    if (data != nullptr || dims != 2 || type != CV_8UC1 || sizes[0] != dst_.height() ||
        sizes[1] != dst_.width()) {
      return cv::Mat::getDefaultAllocator()->allocate(dims, sizes, type, data, step, flags, usage);
    }
    step[0] = static_cast<std::size_t>(dst_.stride());
    step[1] = 1;
    auto* u = new cv::UMatData(this);  // bookkeeping only (~100 bytes); pixels are the caller's
    u->data = u->origdata = dst_.data();
    u->size = step[0] * static_cast<std::size_t>(dst_.height());
    return u;
  }
  bool allocate(cv::UMatData* /*data*/, cv::AccessFlag /*flags*/,
                cv::UMatUsageFlags /*usage*/) const override {
    return false;
  }
  void deallocate(cv::UMatData* u) const override {
    delete u;  // the pixels belong to the caller
  }

 private:
  ImageView<std::uint8_t> dst_;
};

}  // namespace

Result<void> GreyDecoder::decode(const std::string& name, ImageView<std::uint8_t> dst) const {
  if (size_ == 0) {
    return inputError(name + ": empty file");
  }
  const FrameBufferAllocator allocator(dst);
  cv::Mat out;
  out.allocator = const_cast<FrameBufferAllocator*>(&allocator);
  const cv::Mat in(1, static_cast<int>(size_), CV_8UC1, const_cast<unsigned char*>(buffer_.data()));
  try {
    cv::imdecode(in, cv::IMREAD_GRAYSCALE | cv::IMREAD_ANYDEPTH, &out);
  } catch (const cv::Exception& e) {
    return inputError(name + ": cannot decode: " + e.what());
  }
  if (out.empty()) {
    return inputError(name + ": cannot decode (not a PNG/JPEG image or corrupt)");
  }
  if (out.depth() != CV_8U) {
    return inputError(name + ": " + (out.depth() == CV_16U ? "16-bit" : "non-8-bit") +
                      " image; expected 8-bit grey or colour");
  }
  if (out.cols != dst.width() || out.rows != dst.height()) {
    return inputError(name + ": image is " + std::to_string(out.cols) + "x" +
                      std::to_string(out.rows) + ", expected " + std::to_string(dst.width()) + "x" +
                      std::to_string(dst.height()) + " (the camera's size)");
  }
  if (out.data != dst.data()) {
    return makeError(ErrorKind::Internal, name + ": decoder did not write into the frame buffer");
  }
  return ok();
}

bool hasImageExtension(const std::string& name) {
  const std::size_t dot = name.rfind('.');
  if (dot == std::string::npos) {
    return false;
  }
  std::string ext = name.substr(dot + 1);
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  static constexpr std::array<std::string_view, 8> kExt = {"png", "jpg", "jpeg", "pgm",
                                                           "ppm", "bmp", "tif",  "tiff"};
  return std::find(kExt.begin(), kExt.end(), ext) != kExt.end();
}

}  // namespace lumaslam::io::detail
