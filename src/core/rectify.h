#pragma once
// Geometric rectification: resamples frames of a distorted camera into an ideal pinhole camera,
// the model the direct tracker works in (as DSO's Undistort does).
//
// The output pinhole is chosen by RectifyMode:
//   Crop     - the largest pinhole image whose every pixel sees a valid input pixel;
//   Full     - the smallest pinhole image that still contains every input pixel (invalid
//              borders; impossible for lenses that see 180 degrees or more);
//   None     - the input model's own fx fy cx cy (an identity map for Pinhole input);
//   Explicit - fx fy cx cy given by the caller.
// The per-pixel lookup (bilinear taps) is computed once, at create(); remap() then only
// interpolates, allocates nothing and is safe to call from any number of threads at once.
//
// Invalid output pixels (whose ray misses the input image): NaN for float output, 0 for uint8
// output. validMask() says which pixels are valid (1) independent of the pixel type.
//
// Thread-safety: immutable after create(); remap() is reentrant.

#include <array>
#include <cstdint>
#include <optional>
#include <vector>

#include "core/camera.h"
#include "core/camera_spec.h"
#include "core/error.h"
#include "core/image.h"

namespace lumaslam {

// The output pinhole for `mode` at out_width x out_height (0: the input's size). explicit_k is
// fx fy cx cy, used (and required) only for RectifyMode::Explicit.
Result<PinholeModel<double>> computeRectifiedPinhole(
    const Camera& input, RectifyMode mode, int out_width, int out_height,
    const std::optional<std::array<double, 4>>& explicit_k = std::nullopt);

class Rectifier {
 public:
  // From a calibration file's spec: makeCamera(spec), then the output the spec asks for.
  static Result<Rectifier> create(const CameraSpec& spec);
  static Result<Rectifier> create(
      const Camera& input, RectifyMode mode, int out_width = 0, int out_height = 0,
      const std::optional<std::array<double, 4>>& explicit_k = std::nullopt);
  // Any target pinhole (e.g. one shared by a stereo pair).
  static Result<Rectifier> create(const Camera& input, const PinholeModel<double>& output);

  Rectifier(Rectifier&&) noexcept = default;
  Rectifier& operator=(Rectifier&&) noexcept = default;
  Rectifier(const Rectifier&) = delete;
  Rectifier& operator=(const Rectifier&) = delete;
  ~Rectifier() = default;

  [[nodiscard]] const Camera& input() const { return input_; }
  [[nodiscard]] const PinholeModel<double>& output() const { return output_; }
  [[nodiscard]] int width() const { return output_.width(); }
  [[nodiscard]] int height() const { return output_.height(); }

  // Input pixel coordinates sampled by each output pixel (NaN where invalid), e.g. for
  // cv::remap; and the validity mask (1 valid, 0 invalid).
  [[nodiscard]] ImageView<const float> mapX() const { return map_x_.view(); }
  [[nodiscard]] ImageView<const float> mapY() const { return map_y_.view(); }
  [[nodiscard]] ImageView<const std::uint8_t> validMask() const { return valid_.view(); }
  [[nodiscard]] std::size_t validCount() const { return valid_count_; }

  // Bilinear resampling. `in` must have the input camera's size and `out` the output's (checked
  // by assert: sizes are fixed at start-up, so a mismatch is a bug, not bad input).
  void remap(ImageView<const std::uint8_t> in, ImageView<std::uint8_t> out) const;
  void remap(ImageView<const std::uint8_t> in, ImageView<float> out) const;
  void remap(ImageView<const float> in, ImageView<float> out) const;

 private:
  // One output pixel's bilinear lookup: top-left input pixel (x0, y0) and weights of the
  // right/lower neighbours. x0 < 0 marks an invalid pixel.
  struct Tap {
    std::int32_t x0;
    std::int32_t y0;
    float ax;
    float ay;
  };

  Rectifier(const Camera& input, const PinholeModel<double>& output);
  template <typename In, typename Out>
  void remapImpl(ImageView<const In> in, ImageView<Out> out) const;

  Camera input_;
  PinholeModel<double> output_;
  ImageF32 map_x_;
  ImageF32 map_y_;
  ImageU8 valid_;
  std::vector<Tap> taps_;
  std::size_t valid_count_ = 0;
};

}  // namespace lumaslam
