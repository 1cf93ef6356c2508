#pragma once
// The V4L2 pixel formats lumaslam takes, and their conversion to the pipeline's 8-bit grey
// plane (FrameSlot::raw). Pure functions over plain memory: tested without a device.
//
// Supported: GREY (8-bit luma), Y10 / Y12 / Y16 (16-bit little-endian words holding 10, 12 or
// 16 significant bits, kept as the top 8 bits), YUYV (4:2:2, the Y samples), and, for pipelines
// that only give colour (libcamera's vimc), RGB24 / BGR24 (8-bit R,G,B or B,G,R in memory,
// turned into BT.601 luma: Y = (77 R + 150 G + 29 B) / 256; never chosen by "auto"). Anything
// else (MJPEG, Bayer, NV12, the packed Y10P/Y12P forms, multi-planar buffers) is unsupported:
// the driver names the format and stops.
//
// Thread-safety: reentrant.

#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>

#include "core/image.h"

namespace lumaslam::drivers::v4l2 {

enum class PixelFormat { Grey, Y10, Y12, Y16, Yuyv, Rgb24, Bgr24 };

// The V4L2 fourcc of a format (V4L2_PIX_FMT_GREY, ...).
[[nodiscard]] std::uint32_t fourcc(PixelFormat f);
// The format of a fourcc, if lumaslam takes it.
[[nodiscard]] std::optional<PixelFormat> fromFourcc(std::uint32_t fourcc);
// "GREY", "Y10 ", "YUYV": the four characters of a fourcc (non-printing bytes as '?').
[[nodiscard]] std::string fourccString(std::uint32_t fourcc);
// Parses a config name ("GREY", "Y10", "Y12", "Y16", "YUYV", case-insensitive).
[[nodiscard]] std::optional<PixelFormat> parsePixelFormat(std::string_view name);
[[nodiscard]] const char* toString(PixelFormat f);
// Bytes one pixel takes in a row (YUYV: 2, one Y and half a chroma pair; RGB24: 3).
[[nodiscard]] int bytesPerPixel(PixelFormat f);
// Order the driver tries formats in when the config says "auto": the deepest grey first (the
// photometric calibration works on the response, more bits are better), YUYV last.
inline constexpr PixelFormat kAutoOrder[] = {PixelFormat::Y16, PixelFormat::Y12, PixelFormat::Y10,
                                             PixelFormat::Grey, PixelFormat::Yuyv};
// Every format toGrey8 converts.
inline constexpr PixelFormat kAllFormats[] = {
    PixelFormat::Y16,  PixelFormat::Y12,   PixelFormat::Y10,  PixelFormat::Grey,
    PixelFormat::Yuyv, PixelFormat::Rgb24, PixelFormat::Bgr24};

// Converts one frame of `f` (rows of `bytes_per_line` bytes, `bytes_used` bytes valid) into
// dst (dst's size is the frame's). Returns false, writing nothing, when the buffer is shorter
// than the frame needs (a truncated or corrupt buffer). No allocation.
bool toGrey8(PixelFormat f, const std::uint8_t* src, std::size_t bytes_used,
             std::size_t bytes_per_line, ImageView<std::uint8_t> dst);

}  // namespace lumaslam::drivers::v4l2
