#pragma once
// Minimal image containers for the frame path.
//
// ImageView<T> lends pixels (no ownership, trivially copyable); Image<T> owns one contiguous,
// 64-byte aligned allocation made at construction/resize and never again on its own. The frame
// pool allocates all of its Images at start-up so that the per-frame path allocates nothing.
// Stride is in elements, not bytes. Pixel (x, y) is column x, row y.
//
// Thread-safety: like a plain array — concurrent reads are fine, writes need external ordering
// (the pipeline hands a slot to one stage at a time).

#include <cassert>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <new>

namespace lumaslam {

template <typename T>
class ImageView {
 public:
  ImageView() = default;
  ImageView(T* data, int width, int height, std::ptrdiff_t stride)
      : data_(data), width_(width), height_(height), stride_(stride) {}
  ImageView(T* data, int width, int height) : ImageView(data, width, height, width) {}

  [[nodiscard]] int width() const { return width_; }
  [[nodiscard]] int height() const { return height_; }
  [[nodiscard]] std::ptrdiff_t stride() const { return stride_; }
  [[nodiscard]] bool empty() const { return data_ == nullptr || width_ <= 0 || height_ <= 0; }
  [[nodiscard]] std::size_t pixelCount() const {
    return static_cast<std::size_t>(width_) * static_cast<std::size_t>(height_);
  }
  [[nodiscard]] bool isContiguous() const { return stride_ == width_; }

  [[nodiscard]] T* data() const { return data_; }
  [[nodiscard]] T* row(int y) const {
    assert(y >= 0 && y < height_);
    return data_ + static_cast<std::ptrdiff_t>(y) * stride_;
  }
  [[nodiscard]] T& operator()(int x, int y) const {
    assert(x >= 0 && x < width_);
    return row(y)[x];
  }
  // Read-only view of the same pixels.
  [[nodiscard]] ImageView<const T> asConst() const { return {data_, width_, height_, stride_}; }
  operator ImageView<const T>() const { return asConst(); }  // NOLINT(google-explicit-constructor)

 private:
  T* data_ = nullptr;
  int width_ = 0;
  int height_ = 0;
  std::ptrdiff_t stride_ = 0;
};

template <typename T>
class Image {
 public:
  static constexpr std::size_t kAlignment = 64;

  Image() = default;
  Image(int width, int height) { resize(width, height); }
  Image(const Image&) = delete;
  Image& operator=(const Image&) = delete;
  Image(Image&& other) noexcept { swap(other); }
  Image& operator=(Image&& other) noexcept {
    swap(other);
    return *this;
  }
  ~Image() = default;

  // Allocates only when the pixel count grows; call at start-up, never on the frame path.
  void resize(int width, int height) {
    assert(width >= 0 && height >= 0);
    const std::size_t n = static_cast<std::size_t>(width) * static_cast<std::size_t>(height);
    if (n > capacity_) {
      const std::size_t bytes = ((n * sizeof(T) + kAlignment - 1) / kAlignment) * kAlignment;
      void* p = std::aligned_alloc(kAlignment, bytes == 0 ? kAlignment : bytes);
      if (p == nullptr) {
        throw std::bad_alloc();
      }
      storage_.reset(static_cast<T*>(p));
      capacity_ = n;
    }
    width_ = width;
    height_ = height;
  }
  void fill(const T& v) {
    for (std::size_t i = 0; i < pixelCount(); ++i) {
      storage_.get()[i] = v;
    }
  }

  [[nodiscard]] int width() const { return width_; }
  [[nodiscard]] int height() const { return height_; }
  [[nodiscard]] std::size_t pixelCount() const {
    return static_cast<std::size_t>(width_) * static_cast<std::size_t>(height_);
  }
  [[nodiscard]] std::size_t capacity() const { return capacity_; }
  [[nodiscard]] bool empty() const { return pixelCount() == 0; }
  [[nodiscard]] T* data() { return storage_.get(); }
  [[nodiscard]] const T* data() const { return storage_.get(); }
  [[nodiscard]] T& operator()(int x, int y) { return view()(x, y); }
  [[nodiscard]] const T& operator()(int x, int y) const { return view()(x, y); }

  [[nodiscard]] ImageView<T> view() { return {storage_.get(), width_, height_, width_}; }
  [[nodiscard]] ImageView<const T> view() const {
    return {storage_.get(), width_, height_, width_};
  }

 private:
  struct FreeDeleter {
    void operator()(T* p) const { std::free(p); }  // NOLINT(cppcoreguidelines-no-malloc)
  };
  void swap(Image& o) noexcept {
    std::swap(storage_, o.storage_);
    std::swap(capacity_, o.capacity_);
    std::swap(width_, o.width_);
    std::swap(height_, o.height_);
  }

  std::unique_ptr<T, FreeDeleter> storage_;
  std::size_t capacity_ = 0;
  int width_ = 0;
  int height_ = 0;
};

using ImageU8 = Image<std::uint8_t>;
using ImageU16 = Image<std::uint16_t>;
using ImageF32 = Image<float>;

// Copies src into dst row by row (same size; either may have a stride).
template <typename T>
void copyPixels(ImageView<const T> src, ImageView<T> dst) {
  assert(src.width() == dst.width() && src.height() == dst.height());
  for (int y = 0; y < src.height(); ++y) {
    std::memcpy(dst.row(y), src.row(y), static_cast<std::size_t>(src.width()) * sizeof(T));
  }
}

}  // namespace lumaslam
