#pragma once
// Application configuration: the built-in defaults are config/default.yaml compiled into the
// binary (so there is one source of truth for every default), and a --config file overlays
// only the keys it names. Validation happens up front: wrong types, out-of-range values and
// unknown keys are Usage errors naming file, line, key, value and what is expected.
//
// Thread-safety: plain values, reentrant.

#include <cstdint>
#include <string>
#include <vector>

#include "core/error.h"
#include "pipeline/thread_table.h"

namespace lumaslam::app {

enum class PhotometricMode { Auto, File, Off, Online };
using pipeline::SchedPolicy;

const char* toString(PhotometricMode mode);

struct ThreadConfig {
  int cpu = -1;  // -1: any core
  SchedPolicy policy = SchedPolicy::Other;
  int priority = 0;
  int stack_kib = 256;
};

// The thread table entry `name` of a config entry.
pipeline::ThreadSpec threadSpec(const std::string& name, const ThreadConfig& t);

struct AppConfig {
  // dataset:PATH | v4l2:/dev/videoN | libcamera:ID; `run --source` overrides it. Empty in the
  // built-in defaults: `run` then needs --source (a service's config file names its camera).
  std::string source;
  struct Pipeline {
    int pool_slots = 0;
    int ring_capacity = 0;
    int pyramid_levels = 0;
    int warmup_frames = 0;
  } pipeline;
  struct Threads {
    bool lock_memory = false;
    ThreadConfig source;
    ThreadConfig photometric;
    ThreadConfig tracking;
    ThreadConfig mapping;
    ThreadConfig calibration;
    ThreadConfig trigger;  // the GPIO trigger/strobe thread (trigger.mode)
  } threads;
  PhotometricMode photometric_mode = PhotometricMode::Auto;
  // The inline calibration (--photometric online, `lumaslam calibrate`); docs/CALIBRATION.md.
  struct Calibration {
    bool normalize_exposure = true;  // rectify to I' = g[M] invV / e (relative to frame 0)
    int saturated_from = 255;        // raw levels >= this are clipped: not scaled by 1 / e
    bool publish_estimates = true;   // until validated: best estimate (true) or uncorrected
    double republish_change = 0.0;   // an estimate closer than this to the last tables waits
    std::string response_model =
        "auto";  // auto (emor when invemor.txt is found) | emor | quadratic
    int emor_coefficients = 5;
    bool vignette_before_response = true;  // no exposure change yet: fit the vignette alone
    double validation_threshold = 0.01;    // |k^/k - 1| of a good pair
    int validation_pairs = 30;             // good pairs in a row that freeze the calibration
    int validation_misses = 2;             // of those, how many may be over the threshold
    int vignette_pairs = 144;              // frame pairs kept for the vignette fit (memory)
    // max(k, 1/k) of a vignette pair; 0: any; -1 (auto): 1.42 under lumaslam's exposure
    // control (its sweep makes such pairs), else any.
    double vignette_max_ratio = -1.0;
    bool vignette_weight_by_noise = true;    // vignette_weighting: noise | uniform
    bool vignette_refine_similarity = true;  // vignette_refine: similarity | shift
    bool response_store_by_coverage = true;  // response_store: coverage | fifo
    double failure_median = 0.03;            // median error over the window that re-opens it
    int history_frames = 36;                 // frames kept (raw image + tracks each)
    int vignette_gap = 30;                   // frames between the two frames of a vignette pair
    int estimate_every = 10;                 // frames between re-estimations
    int max_features = 600;                  // ORB features tracked per frame
    bool persist = true;  // save the validated calibration under <out>/photometric, reuse it
  } calibration;
  // ORB feature tracking on the tracking thread (src/slam/features).
  struct Features {
    // auto: only when the inline calibration consumes the tracks; always: also without it
    // (what the SLAM stages will need; today it measures the tracking cost on its own).
    bool always = false;
    // With the inline calibration: 0 on the full frame; 1 on the frame halved (a quarter of
    // the cost); -1 halved when the SLAM runs halved (embedded preset). Without it (tracks only
    // to initialise the SLAM) always the full frame.
    int downscale = -1;
  } features;
  // The SLAM on the tracking thread (src/slam/direct; docs/DIRECT.md).
  struct Slam {
    bool enabled = true;
    std::string preset = "default";  // default | embedded
    int active_points = 0;           // 0: the preset's
    int keyframes = 0;               // window size, 0: the preset's
    int candidates = 0;              // candidate points selected per keyframe, 0: the preset's
    // Second activation pass (direct::OdometryConfig::max_pixel_interval), px; 0 off, -1: the
    // preset's (default off, embedded 8).
    double activation_pixel_interval = -1.0;
    int max_frames = 200000;  // trajectory records kept (memory bound)
    int downscale = -1;       // 0 full resolution, 1 half; -1: the preset's
    // The mapping on its own thread: async (tracking never waits) or sync (tracking waits for
    // the previous frame's mapping: deterministic; datasets replayed as fast as possible only);
    // auto: sync for such a replay, async at a camera's pace.
    std::string mapping = "auto";
    int max_backlog = 2;  // async, real time: frames behind beyond which tracing is skipped
    int max_lead = 2;     // async, replay: frames the tracking may run ahead of the mapping
  } slam;
  // A live source's camera: DSO camera.txt (its size is the capture size unless v4l2.width/height
  // say otherwise); pcalib.txt / vignette.png beside it are the `--photometric file` calibration.
  std::string camera;
  struct V4l2 {
    int width = 0;  // 0: the camera file's
    int height = 0;
    std::string pixel_format = "auto";
    double fps = 30.0;
    int input = -1;
    int buffers = 4;
    std::string exposure = "leave";  // leave | auto | manual
    double exposure_us = 0.0;
    double exposure_unit_us = 0.0;
    double gain = -1.0;
    double gain_scale = 1.0;
    std::string controls = "read";  // read | request (drivers/v4l2/v4l2_source.h)
    std::string media_device;
    int timeout_ms = 1000;
    int timeouts_before_reopen = 3;
    int reopen_backoff_ms = 100;
    int reopen_backoff_max_ms = 5000;
    int max_reopen_attempts = 0;
  } v4l2;
  // A camera through libcamera (drivers/libcamera/libcamera_source.h).
  struct Libcamera {
    std::string pixel_format = "auto";  // auto | R8 | YUV420 | NV12 | YUYV | BGR888 | RGB888
    int buffers = 4;
    double fps = 30.0;               // FrameDurationLimits when the camera has it (0: leave)
    std::string exposure = "leave";  // leave | auto | manual
    double exposure_us = 0.0;
    double gain = -1.0;  // -1: leave
    int timeout_ms = 1000;
    int reacquire_backoff_ms = 100;  // after a disconnect: re-acquire by id, backoff doubling
    int reacquire_backoff_max_ms = 5000;
    int max_reacquire_attempts = 0;  // 0 = keep trying
  } libcamera;
  // A GPIO line beside a live camera (drivers/gpio/triggered_source.h, docs/CAMERAS.md).
  struct Trigger {
    std::string mode = "off";  // off | trigger | strobe
    std::string chip;          // "" = find the line by name on any chip
    std::string line;          // offset (with chip) or name
    bool active_low = false;
    double rate_hz = 0.0;                     // trigger: 0 = v4l2.fps
    int pulse_us = 1000;                      // trigger: pulse width
    std::vector<std::int64_t> pulse_plan_us;  // trigger: widths cycled per pulse (empty: pulse_us)
    bool exposure_from_pulse = false;  // trigger: exposure-unknown frames take the pulse width
    std::string edge = "rising";       // strobe: rising | falling
    int offset_us = 0;                 // frame time stamp - edge time
    int window_us = 5000;              // a frame's edge lies within +- this of the expected time
    int pending_edges = 64;            // edges held for matching (memory bound)
  } trigger;
  // Who sets a live camera's exposure: the camera, or lumaslam (pipeline/exposure_control.h).
  struct ExposureControl {
    bool lumaslam = false;  // mode: camera | lumaslam
    double target_mean = 105.0;
    double smoothing = 0.35;
    double min_us = 50.0;
    double max_us = 0.0;
    double sweep_octaves = 3.0;
    double sweep_period_s = 8.0;
    int sweep_steps = 8;
  } exposure_control;
  struct Player {
    bool realtime = false;
    std::int64_t max_frames = 0;
  } player;
  double progress_interval_s = 1.0;
};

// The text of config/default.yaml as compiled into the binary.
const char* defaultConfigText();

// Parses YAML text (named `source_name` in messages) over `base`.
Result<AppConfig> parseConfig(const std::string& yaml_text, const std::string& source_name,
                              const AppConfig& base);

// Built-in defaults overlaid with the file at `path` (none when empty).
Result<AppConfig> loadConfig(const std::string& path);

}  // namespace lumaslam::app
