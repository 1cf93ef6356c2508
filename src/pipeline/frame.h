#pragma once
// One frame as it travels through the pipeline (DESIGN.md §2–3).
//
// FrameMeta is plain data: it is written by the source and read/extended by each stage while
// that stage owns the slot (ownership is handed over through the SPSC rings with
// acquire/release ordering, so no field needs to be atomic). It is trivially copyable so that
// stages can keep a copy of the last frame's metadata, and so that a later status page or log
// writer can memcpy it without touching the heap.
//
// FrameSlot is one preallocated entry of the FramePool. Why the photometric output lives in the
// pyramid's level 0 instead of a separate `image` plane: the rectified image *is* level 0 of the
// tracking pyramid, so writing it there saves one full-frame float copy per frame and one float
// plane per slot (1.2 MB at 640x480). `image()` names that plane for stages that only want it.
//
// Thread-safety: thread-bound to whichever stage currently owns the slot.

#include <array>
#include <cstddef>
#include <cstdint>
#include <type_traits>
#include <vector>

#include "core/image.h"
#include "core/pyramid.h"
#include "slam/direct/frame_track.h"
#include "slam/features/features.h"

namespace lumaslam::pipeline {

// Most stages a Runner wires after the source (photometric, tracking front half, ...). Fixed so
// that the per-stage timestamps are a plain array inside the metadata.
inline constexpr int kMaxStages = 4;

// Cache line size used to keep data written by different threads apart.
// std::hardware_destructive_interference_size varies with -mtune (GCC warns when a header uses
// it), so fix it: 64 bytes covers the Cortex-A and x86 parts we run on.
inline constexpr std::size_t kCacheLine = 64;

// Index of a slot in the FramePool. 32 bits so that ring cells are a lock-free atomic everywhere.
using SlotIndex = std::uint32_t;
inline constexpr SlotIndex kInvalidSlot = 0xFFFFFFFFU;

enum FrameFlag : std::uint32_t {
  FlagNone = 0,
  FlagDroppedBefore = 1U << 0,    // at least one frame before this one was lost (gap in sequence)
  FlagExposureUnknown = 1U << 1,  // exposure_us is not from the driver/dataset
  FlagGainUnknown = 1U << 2,      // analogue_gain is not from the driver
  FlagTriggerPresent = 1U << 3,   // t_trigger_ns holds a GPIO edge time
};

struct FrameMeta {
  std::uint64_t sequence = 0;      // source's frame counter; gaps mean lost frames
  std::int64_t t_sensor_ns = 0;    // exposure time stamp in the source's clock (monotonic)
  std::int64_t t_trigger_ns = -1;  // GPIO trigger edge, -1 when there is none
  float exposure_us = 0.0F;        // valid unless FlagExposureUnknown
  float analogue_gain = 1.0F;      // valid unless FlagGainUnknown
  std::uint32_t flags = FlagNone;  // FrameFlag bits
  std::int64_t t_enqueue_ns = 0;   // CLOCK_MONOTONIC when the source handed it on (latency)
  // CLOCK_MONOTONIC when stage i finished with it; 0 if the stage has not run.
  std::array<std::int64_t, kMaxStages> t_stage_done_ns{};
  // Photometric tables the frame was rectified with (photometric/correction.h): their version
  // and CorrectionFlag bits (identity, estimate, validated, from file).
  std::uint64_t correction_version = 0;
  std::uint32_t correction_flags = 0;
  float correction_scale = 1.0F;  // exposure scale the correction applied (e_ref / e)

  [[nodiscard]] bool has(FrameFlag f) const { return (flags & f) != 0U; }
};

static_assert(std::is_trivially_copyable_v<FrameMeta>, "FrameMeta is copied as plain bytes");
static_assert(std::is_standard_layout_v<FrameMeta>, "FrameMeta crosses module boundaries");

struct FrameSlot {
  FrameMeta meta;
  ImageU8 raw;         // what the source delivered (8-bit grey)
  PyramidF32 pyramid;  // level 0 = photometrically corrected image; coarser levels from it
  // The front end's ORB tracks of this frame (capacity fixed by the pool; num_tracks used), so
  // that a stage on another thread reads them with the frame.
  std::vector<features::TrackPoint> tracks;
  std::uint32_t num_tracks = 0;
  bool tracks_valid = false;  // the front end tracked this frame
  // The direct tracking's result for this frame (the tracking stage writes it, the mapping
  // stage reads it).
  direct::FrameTrack track;

  // The photometrically corrected full-resolution image (pyramid level 0).
  [[nodiscard]] ImageView<float> image() { return pyramid.level(0); }
  [[nodiscard]] ImageView<const float> image() const { return pyramid.level(0); }
};

}  // namespace lumaslam::pipeline
