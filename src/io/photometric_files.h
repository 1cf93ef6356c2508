#pragma once
// DSO's photometric calibration files.
//
// pcalib.txt: the inverse response g(M) for M = 0..255, 256 numbers separated by any whitespace
//   (DSO writes them on one line). Must be strictly increasing (g is invertible). The range is
//   kept as written: TUM monoVO's curves run 0..255, but others (ShutTUM) do not start at 0.
// vignette.png: the attenuation V(x) as an 8- or 16-bit grey PNG of the raw (input) image size,
//   scaled on read so that its maximum is 1.0. The writer stores 16 bits, max = 65535.
//
// Thread-safety: free functions, reentrant.

#include <array>
#include <string>
#include <string_view>

#include "core/error.h"
#include "core/image.h"

namespace lumaslam::io {

using InverseResponse = std::array<float, 256>;

// `name` is used in error messages.
Result<InverseResponse> parsePcalib(std::string_view text, const std::string& name);
Result<InverseResponse> readPcalib(const std::string& path);
// One line of 256 values, as DSO writes it. Rejects a non-finite or non-increasing curve.
Result<void> writePcalib(const std::string& path, const InverseResponse& g);

// expected_width/height: the camera's input size; 0 skips the check. Rejects a colour image
// (a vignette is a single channel; converting colour would hide a wrong file) and an all-zero one.
Result<ImageF32> readVignette(const std::string& path, int expected_width = 0,
                              int expected_height = 0);
// 16-bit grey PNG, scaled so that the maximum of `v` is 65535. Rejects negative or non-finite
// values and an all-zero image.
Result<void> writeVignette(const std::string& path, ImageView<const float> v);

}  // namespace lumaslam::io
