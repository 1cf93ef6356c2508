#include "app/config.h"

#include <fstream>
#include <initializer_list>
#include <set>
#include <sstream>
#include <string_view>

#include <fmt/format.h>
#include <yaml-cpp/yaml.h>

#include "app/default_config.h"

namespace lumaslam::app {
namespace {

// Walks one YAML mapping, remembering which keys were read so that unknown ones are rejected
// with their line. Every accessor writes an error message and returns false on bad input; the
// first error wins.
class Section {
 public:
  Section(const YAML::Node& node, std::string file, std::string path, std::string* error)
      : node_(node), file_(std::move(file)), path_(std::move(path)), error_(error) {
    if (node_ && !node_.IsMap()) {
      fail(node_, "expected a mapping of keys");
    }
  }

  [[nodiscard]] Section child(const std::string& key) {
    seen_.insert(key);
    return {lookup(key), file_, qualified(key), error_};
  }

  void integer(const std::string& key, std::int64_t lo, std::int64_t hi, std::int64_t* out) {
    const YAML::Node v = get(key);
    if (!v) {
      return;
    }
    std::int64_t x = 0;
    if (!v.IsScalar() || !YAML::convert<std::int64_t>::decode(v, x)) {
      fail(v, fmt::format("key '{}': expected an integer in [{}, {}], got '{}'", qualified(key), lo,
                          hi, text(v)));
      return;
    }
    if (x < lo || x > hi) {
      fail(v, fmt::format("key '{}': expected an integer in [{}, {}], got {}", qualified(key), lo,
                          hi, x));
      return;
    }
    *out = x;
  }
  // A list of 1..max_count integers in [lo, hi].
  void integerList(const std::string& key, std::int64_t lo, std::int64_t hi, std::size_t max_count,
                   std::vector<std::int64_t>* out) {
    const YAML::Node v = get(key);
    if (!v) {
      return;
    }
    const auto bad = [&](const std::string& got) {
      fail(v, fmt::format("key '{}': expected a list of 1 to {} integers in [{}, {}], got {}",
                          qualified(key), max_count, lo, hi, got));
    };
    if (!v.IsSequence() || v.size() == 0 || v.size() > max_count) {
      bad(v.IsSequence() ? fmt::format("{} entries", v.size()) : "'" + text(v) + "'");
      return;
    }
    std::vector<std::int64_t> xs;
    for (const YAML::Node& e : v) {
      std::int64_t x = 0;
      if (!e.IsScalar() || !YAML::convert<std::int64_t>::decode(e, x) || x < lo || x > hi) {
        bad("'" + text(e) + "'");
        return;
      }
      xs.push_back(x);
    }
    *out = std::move(xs);
  }
  void integer(const std::string& key, int lo, int hi, int* out) {
    std::int64_t x = *out;
    integer(key, static_cast<std::int64_t>(lo), static_cast<std::int64_t>(hi), &x);
    *out = static_cast<int>(x);
  }
  void real(const std::string& key, double lo, double hi, double* out) {
    const YAML::Node v = get(key);
    if (!v) {
      return;
    }
    double x = 0;
    if (!v.IsScalar() || !YAML::convert<double>::decode(v, x) || !(x >= lo && x <= hi)) {
      fail(v, fmt::format("key '{}': expected a number in [{}, {}], got '{}'", qualified(key), lo,
                          hi, text(v)));
      return;
    }
    *out = x;
  }
  // `auto` (stored as -1), 0 (off) or a number in [lo, hi].
  void autoZeroOrReal(const std::string& key, double lo, double hi, double* out) {
    const YAML::Node v = get(key);
    if (!v) {
      return;
    }
    if (v.IsScalar() && v.Scalar() == "auto") {
      *out = -1.0;
      return;
    }
    double x = 0;
    if (!v.IsScalar() || !YAML::convert<double>::decode(v, x) ||
        !(x == 0.0 || (x >= lo && x <= hi))) {
      fail(v, fmt::format("key '{}': expected auto, 0 (off) or a number in [{}, {}], got '{}'",
                          qualified(key), lo, hi, text(v)));
      return;
    }
    *out = x;
  }
  void boolean(const std::string& key, bool* out) {
    const YAML::Node v = get(key);
    if (!v) {
      return;
    }
    bool x = false;
    if (!v.IsScalar() || !YAML::convert<bool>::decode(v, x)) {
      fail(v, fmt::format("key '{}': expected true or false, got '{}'", qualified(key), text(v)));
      return;
    }
    *out = x;
  }
  // A non-empty string (a YAML scalar).
  void string(const std::string& key, std::string* out) {
    const YAML::Node v = get(key);
    if (!v) {
      return;
    }
    if (!v.IsScalar() || v.Scalar().empty()) {
      fail(v,
           fmt::format("key '{}': expected a non-empty string, got '{}'", qualified(key), text(v)));
      return;
    }
    *out = v.Scalar();
  }
  template <typename E>
  void choice(const std::string& key, std::initializer_list<std::pair<const char*, E>> options,
              E* out) {
    const YAML::Node v = get(key);
    if (!v) {
      return;
    }
    std::string names;
    for (const auto& [name, value] : options) {
      if (v.IsScalar() && v.Scalar() == name) {
        *out = value;
        return;
      }
      names += names.empty() ? fmt::format("'{}'", name) : fmt::format(", '{}'", name);
    }
    fail(v, fmt::format("key '{}': expected one of {}, got '{}'", qualified(key), names, text(v)));
  }

  // Call after reading every known key: any other key is an error.
  void rejectUnknown() {
    if (!node_ || !node_.IsMap()) {
      return;
    }
    for (const auto& kv : node_) {
      const auto key = kv.first.as<std::string>();
      if (seen_.count(key) == 0) {
        std::string known;
        for (const auto& k : seen_) {
          known += known.empty() ? k : ", " + k;
        }
        fail(kv.first, fmt::format("unknown key '{}' (known here: {})", qualified(key), known));
        return;
      }
    }
  }

 private:
  [[nodiscard]] YAML::Node get(const std::string& key) {
    seen_.insert(key);
    YAML::Node v = lookup(key);
    if (v && v.IsNull()) {
      fail(v, fmt::format("key '{}': has no value", qualified(key)));
      return {};
    }
    return v;
  }
  // Const lookup: yaml-cpp's non-const operator[] inserts missing keys into the document.
  [[nodiscard]] YAML::Node lookup(const std::string& key) const {
    const YAML::Node& n = node_;
    if (!n || !n.IsMap()) {
      return YAML::Node(YAML::NodeType::Undefined);  // Node() would be a *defined* null
    }
    return n[key];
  }
  [[nodiscard]] std::string qualified(const std::string& key) const {
    return path_.empty() ? key : path_ + "." + key;
  }
  static std::string text(const YAML::Node& v) {
    if (v.IsScalar()) {
      return v.Scalar();
    }
    return v.IsMap() ? "a mapping" : v.IsSequence() ? "a list" : "nothing";
  }
  void fail(const YAML::Node& at, const std::string& what) {
    if (error_->empty()) {
      *error_ = fmt::format("{}:{}: {}", file_, at.Mark().line + 1, what);
    }
  }

  YAML::Node node_;
  std::string file_;
  std::string path_;
  std::string* error_;
  std::set<std::string> seen_;
};

}  // namespace

pipeline::ThreadSpec threadSpec(const std::string& name, const ThreadConfig& t) {
  pipeline::ThreadSpec spec;
  spec.name = name;
  spec.cpu = t.cpu;
  spec.policy = t.policy;
  spec.priority = t.priority;
  spec.stack_bytes = static_cast<std::size_t>(t.stack_kib) * 1024;
  return spec;
}

namespace {

void readThread(Section section, ThreadConfig* t) {
  section.integer("cpu", -1, 1023, &t->cpu);
  section.choice<SchedPolicy>(
      "policy",
      {{"other", SchedPolicy::Other}, {"fifo", SchedPolicy::Fifo}, {"rr", SchedPolicy::Rr}},
      &t->policy);
  section.integer("priority", 0, 49, &t->priority);
  section.integer("stack_kib", 64, 65536, &t->stack_kib);
  section.rejectUnknown();
}

}  // namespace

const char* toString(PhotometricMode mode) {
  switch (mode) {
    case PhotometricMode::Auto:
      return "auto";
    case PhotometricMode::File:
      return "file";
    case PhotometricMode::Off:
      return "off";
    case PhotometricMode::Online:
      return "online";
  }
  return "?";
}

const char* defaultConfigText() {
  return kDefaultConfigYaml;
}

Result<AppConfig> parseConfig(const std::string& yaml_text, const std::string& source_name,
                              const AppConfig& base) {
  YAML::Node root;
  try {
    root = YAML::Load(yaml_text);
  } catch (const YAML::Exception& e) {
    return usageError(
        fmt::format("{}:{}: not valid YAML: {}", source_name, e.mark.line + 1, e.msg));
  }
  AppConfig cfg = base;
  std::string error;
  if (root.IsNull()) {
    return cfg;  // an empty file changes nothing
  }
  Section top(root, source_name, "", &error);
  top.string("source", &cfg.source);
  {
    Section s = top.child("pipeline");
    s.integer("pool_slots", 4, 4096, &cfg.pipeline.pool_slots);
    s.integer("ring_capacity", 2, 1024, &cfg.pipeline.ring_capacity);
    s.integer("pyramid_levels", 1, 8, &cfg.pipeline.pyramid_levels);
    s.integer("warmup_frames", 0, 100000, &cfg.pipeline.warmup_frames);
    s.rejectUnknown();
  }
  {
    Section s = top.child("threads");
    s.boolean("lock_memory", &cfg.threads.lock_memory);
    readThread(s.child("source"), &cfg.threads.source);
    readThread(s.child("photometric"), &cfg.threads.photometric);
    readThread(s.child("tracking"), &cfg.threads.tracking);
    readThread(s.child("mapping"), &cfg.threads.mapping);
    readThread(s.child("calibration"), &cfg.threads.calibration);
    readThread(s.child("trigger"), &cfg.threads.trigger);
    s.rejectUnknown();
  }
  {
    Section s = top.child("photometric");
    s.choice<PhotometricMode>("mode",
                              {{"auto", PhotometricMode::Auto},
                               {"file", PhotometricMode::File},
                               {"off", PhotometricMode::Off},
                               {"online", PhotometricMode::Online}},
                              &cfg.photometric_mode);
    AppConfig::Calibration& c = cfg.calibration;
    s.boolean("normalize_exposure", &c.normalize_exposure);
    s.integer("saturated_from", 1, 256, &c.saturated_from);
    bool uncorrected = !c.publish_estimates;
    s.choice<bool>("until_validated", {{"estimate", false}, {"uncorrected", true}}, &uncorrected);
    c.publish_estimates = !uncorrected;
    s.real("republish_change", 0.0, 1.0, &c.republish_change);
    s.choice<std::string>("response_model",
                          {{"auto", "auto"}, {"emor", "emor"}, {"quadratic", "quadratic"}},
                          &c.response_model);
    s.integer("emor_coefficients", 1, 25, &c.emor_coefficients);
    s.boolean("vignette_before_response", &c.vignette_before_response);
    s.real("validation_threshold", 1e-4, 0.5, &c.validation_threshold);
    s.integer("validation_pairs", 1, 10000, &c.validation_pairs);
    s.integer("validation_misses", 0, 10000, &c.validation_misses);
    s.integer("vignette_pairs", 1, 4096, &c.vignette_pairs);
    s.autoZeroOrReal("vignette_max_ratio", 1.0, 1000.0, &c.vignette_max_ratio);
    s.choice<bool>("vignette_weighting", {{"noise", true}, {"uniform", false}},
                   &c.vignette_weight_by_noise);
    s.choice<bool>("vignette_refine", {{"similarity", true}, {"shift", false}},
                   &c.vignette_refine_similarity);
    s.choice<bool>("response_store", {{"coverage", true}, {"fifo", false}},
                   &c.response_store_by_coverage);
    s.real("failure_median", 1e-4, 1.0, &c.failure_median);
    s.integer("history_frames", 4, 512, &c.history_frames);
    s.integer("vignette_gap", 1, 510, &c.vignette_gap);
    s.integer("estimate_every", 1, 10000, &c.estimate_every);
    s.integer("max_features", 50, 5000, &c.max_features);
    s.boolean("persist", &c.persist);
    s.rejectUnknown();
  }
  {
    Section s = top.child("features");
    s.choice<bool>("track", {{"auto", false}, {"always", true}}, &cfg.features.always);
    s.integer("downscale", -1, 1, &cfg.features.downscale);
    s.rejectUnknown();
  }
  {
    Section s = top.child("slam");
    s.boolean("enabled", &cfg.slam.enabled);
    s.choice<std::string>("preset", {{"default", "default"}, {"embedded", "embedded"}},
                          &cfg.slam.preset);
    s.integer("active_points", 0, 20000, &cfg.slam.active_points);
    s.integer("keyframes", 0, 8, &cfg.slam.keyframes);
    s.integer("candidates", 0, 20000, &cfg.slam.candidates);
    s.real("activation_pixel_interval", -1.0, 100.0, &cfg.slam.activation_pixel_interval);
    s.integer("max_frames", 1, 100000000, &cfg.slam.max_frames);
    s.integer("downscale", -1, 1, &cfg.slam.downscale);
    s.choice<std::string>("mapping", {{"auto", "auto"}, {"async", "async"}, {"sync", "sync"}},
                          &cfg.slam.mapping);
    s.integer("max_backlog", 0, 1000, &cfg.slam.max_backlog);
    s.integer("max_lead", 0, 1000, &cfg.slam.max_lead);
    s.rejectUnknown();
  }
  top.string("camera", &cfg.camera);
  {
    Section s = top.child("v4l2");
    AppConfig::V4l2& v = cfg.v4l2;
    s.integer("width", 0, 16384, &v.width);
    s.integer("height", 0, 16384, &v.height);
    s.choice<std::string>("pixel_format",
                          {{"auto", "auto"},
                           {"GREY", "GREY"},
                           {"Y10", "Y10"},
                           {"Y12", "Y12"},
                           {"Y16", "Y16"},
                           {"YUYV", "YUYV"}},
                          &v.pixel_format);
    s.real("fps", 0.0, 1000.0, &v.fps);
    s.integer("input", -1, 255, &v.input);
    s.integer("buffers", 2, 32, &v.buffers);
    s.choice<std::string>("exposure", {{"leave", "leave"}, {"auto", "auto"}, {"manual", "manual"}},
                          &v.exposure);
    s.real("exposure_us", 0.0, 1e8, &v.exposure_us);
    s.real("exposure_unit_us", 0.0, 1e6, &v.exposure_unit_us);
    s.real("gain", -1.0, 1e6, &v.gain);
    s.real("gain_scale", 1e-9, 1e9, &v.gain_scale);
    s.choice<std::string>("controls", {{"read", "read"}, {"request", "request"}}, &v.controls);
    s.string("media_device", &v.media_device);
    s.integer("timeout_ms", 10, 600000, &v.timeout_ms);
    s.integer("timeouts_before_reopen", 1, 1000, &v.timeouts_before_reopen);
    s.integer("reopen_backoff_ms", 1, 600000, &v.reopen_backoff_ms);
    s.integer("reopen_backoff_max_ms", 1, 3600000, &v.reopen_backoff_max_ms);
    s.integer("max_reopen_attempts", 0, 1000000, &v.max_reopen_attempts);
    s.rejectUnknown();
  }
  {
    Section s = top.child("libcamera");
    AppConfig::Libcamera& l = cfg.libcamera;
    s.choice<std::string>("pixel_format",
                          {{"auto", "auto"},
                           {"R8", "R8"},
                           {"YUV420", "YUV420"},
                           {"NV12", "NV12"},
                           {"YUYV", "YUYV"},
                           {"BGR888", "BGR888"},
                           {"RGB888", "RGB888"}},
                          &l.pixel_format);
    s.integer("buffers", 2, 32, &l.buffers);
    s.real("fps", 0.0, 1000.0, &l.fps);
    s.choice<std::string>("exposure", {{"leave", "leave"}, {"auto", "auto"}, {"manual", "manual"}},
                          &l.exposure);
    s.real("exposure_us", 0.0, 1e8, &l.exposure_us);
    s.real("gain", -1.0, 1e6, &l.gain);
    s.integer("timeout_ms", 10, 600000, &l.timeout_ms);
    s.integer("reacquire_backoff_ms", 1, 600000, &l.reacquire_backoff_ms);
    s.integer("reacquire_backoff_max_ms", 1, 3600000, &l.reacquire_backoff_max_ms);
    s.integer("max_reacquire_attempts", 0, 1000000, &l.max_reacquire_attempts);
    s.rejectUnknown();
  }
  {
    Section s = top.child("exposure_control");
    AppConfig::ExposureControl& e = cfg.exposure_control;
    s.choice<bool>("mode", {{"camera", false}, {"lumaslam", true}}, &e.lumaslam);
    s.real("target_mean", 5.0, 250.0, &e.target_mean);
    s.real("smoothing", 0.01, 1.0, &e.smoothing);
    s.real("min_us", 1.0, 1e7, &e.min_us);
    s.real("max_us", 0.0, 1e7, &e.max_us);
    s.real("sweep_octaves", 0.0, 8.0, &e.sweep_octaves);
    s.real("sweep_period_s", 0.5, 600.0, &e.sweep_period_s);
    s.integer("sweep_steps", 0, 1000, &e.sweep_steps);
    s.rejectUnknown();
  }
  {
    Section s = top.child("trigger");
    AppConfig::Trigger& t = cfg.trigger;
    s.choice<std::string>("mode", {{"off", "off"}, {"trigger", "trigger"}, {"strobe", "strobe"}},
                          &t.mode);
    s.string("chip", &t.chip);
    s.string("line", &t.line);
    s.boolean("active_low", &t.active_low);
    s.real("rate_hz", 0.0, 10000.0, &t.rate_hz);
    s.integer("pulse_us", 1, 10'000'000, &t.pulse_us);
    s.integerList("pulse_plan_us", 1, 10'000'000, 64, &t.pulse_plan_us);
    s.boolean("exposure_from_pulse", &t.exposure_from_pulse);
    s.choice<std::string>("edge", {{"rising", "rising"}, {"falling", "falling"}}, &t.edge);
    s.integer("offset_us", -10'000'000, 10'000'000, &t.offset_us);
    s.integer("window_us", 1, 10'000'000, &t.window_us);
    s.integer("pending_edges", 2, 4096, &t.pending_edges);
    s.rejectUnknown();
  }
  {
    Section s = top.child("player");
    s.boolean("realtime", &cfg.player.realtime);
    s.integer("max_frames", std::int64_t{0}, std::int64_t{1} << 40, &cfg.player.max_frames);
    s.rejectUnknown();
  }
  {
    Section s = top.child("output");
    s.real("progress_interval_s", 0.0, 3600.0, &cfg.progress_interval_s);
    s.rejectUnknown();
  }
  top.rejectUnknown();
  if (error.empty() && cfg.calibration.vignette_gap >= cfg.calibration.history_frames) {
    error = fmt::format(
        "{}: key 'photometric.vignette_gap': expected less than photometric.history_frames ({}), "
        "got {}",
        source_name, cfg.calibration.history_frames, cfg.calibration.vignette_gap);
  }
  if (error.empty() && cfg.calibration.validation_misses >= cfg.calibration.validation_pairs) {
    error = fmt::format(
        "{}: key 'photometric.validation_misses': expected less than "
        "photometric.validation_pairs ({}), got {}",
        source_name, cfg.calibration.validation_pairs, cfg.calibration.validation_misses);
  }
  if (error.empty() && cfg.trigger.mode != "off" && cfg.trigger.line.empty()) {
    error = fmt::format(
        "{}: key 'trigger.line': trigger.mode {} needs the GPIO line (an offset "
        "with trigger.chip, or a line name)",
        source_name, cfg.trigger.mode);
  }
  if (error.empty()) {
    const int cap = cfg.pipeline.ring_capacity;
    if ((cap & (cap - 1)) != 0) {
      error = fmt::format("{}: key 'pipeline.ring_capacity': expected a power of two, got {}",
                          source_name, cap);
    } else if (cfg.pipeline.pool_slots < 2 * cap + 4) {
      // Every ring may be full at once, plus one slot in each stage and the producer's.
      error = fmt::format(
          "{}: key 'pipeline.pool_slots': expected at least 2 * ring_capacity + 4 = {}, got {}",
          source_name, 2 * cap + 4, cfg.pipeline.pool_slots);
    }
  }
  if (!error.empty()) {
    return usageError(error);
  }
  return cfg;
}

Result<AppConfig> loadConfig(const std::string& path) {
  auto base = parseConfig(defaultConfigText(), "<built-in config/default.yaml>", AppConfig{});
  if (!base) {
    return base;  // a broken built-in default is a bug, but report it like any config error
  }
  if (path.empty()) {
    return base;
  }
  std::ifstream in(path);
  if (!in) {
    return usageError(fmt::format("{}: cannot open config file", path));
  }
  std::stringstream ss;
  ss << in.rdbuf();
  return parseConfig(ss.str(), path, *base);
}

}  // namespace lumaslam::app
