#pragma once
// Internal: decodes PNG/JPEG bytes as 8-bit grey straight into a caller's buffer, and reads
// files into a reusable byte buffer, so that loading a frame allocates nothing of ours once the
// buffer has grown to the largest file (the codec libraries may still allocate internally).
//
// Thread-safety: thread-bound (owns the scratch buffer).

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "core/error.h"
#include "core/image.h"

namespace lumaslam::io::detail {

class GreyDecoder {
 public:
  // Reads `path` into the internal buffer (grows it only if the file is larger than any before).
  Result<void> readFile(const std::string& path);
  // Buffer to fill by hand (zip entries): at least n bytes, contents undefined.
  unsigned char* reserve(std::size_t n);
  void setSize(std::size_t n) { size_ = n; }

  // Decodes the buffer's first size() bytes into dst. Colour is converted to grey; 16-bit images
  // and images of a size other than dst's are rejected, naming `name`.
  Result<void> decode(const std::string& name, ImageView<std::uint8_t> dst) const;

  [[nodiscard]] std::size_t size() const { return size_; }
  [[nodiscard]] std::size_t capacity() const { return buffer_.size(); }

 private:
  std::vector<unsigned char> buffer_;
  std::size_t size_ = 0;
};

// True for a file name with an image extension this module decodes (png, jpg, jpeg, pgm, ppm,
// bmp, tif, tiff; case-insensitive).
bool hasImageExtension(const std::string& name);

}  // namespace lumaslam::io::detail
