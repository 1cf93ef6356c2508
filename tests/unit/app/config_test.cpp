#include "app/config.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

namespace lumaslam::app {
namespace {

using ::testing::HasSubstr;

AppConfig defaults() {
  auto cfg = parseConfig(defaultConfigText(), "default.yaml", AppConfig{});
  EXPECT_TRUE(cfg.has_value()) << cfg.error().message;
  return *cfg;
}

std::string errorOf(const std::string& yaml) {
  auto cfg = parseConfig(yaml, "user.yaml", defaults());
  EXPECT_FALSE(cfg.has_value()) << "accepted:\n" << yaml;
  return cfg ? std::string() : cfg.error().message;
}

TEST(Config, BuiltInDefaultsParseAndAreSane) {
  const AppConfig cfg = defaults();
  EXPECT_EQ(cfg.pipeline.pool_slots, 40);
  EXPECT_EQ(cfg.pipeline.ring_capacity, 8);
  // Every ring of the four stages (photometric, front end, tracking, mapping) can fill.
  EXPECT_GE(cfg.pipeline.pool_slots, 4 * cfg.pipeline.ring_capacity + 5);
  EXPECT_EQ(cfg.threads.mapping.policy, SchedPolicy::Other);  // throughput, off the RT budget
  EXPECT_EQ(cfg.slam.mapping, "auto");
  EXPECT_GE(cfg.pipeline.pyramid_levels, 1);
  EXPECT_EQ(cfg.photometric_mode, PhotometricMode::Auto);
  EXPECT_EQ(cfg.threads.tracking.policy, SchedPolicy::Fifo);
  EXPECT_LT(cfg.threads.tracking.priority, 50);
}

TEST(Config, OverlayChangesOnlyNamedKeys) {
  auto cfg = parseConfig("pipeline:\n  pool_slots: 32\n", "user.yaml", defaults());
  ASSERT_TRUE(cfg) << cfg.error().message;
  EXPECT_EQ(cfg->pipeline.pool_slots, 32);
  EXPECT_EQ(cfg->pipeline.ring_capacity, defaults().pipeline.ring_capacity);
}

TEST(Config, EmptyFileKeepsDefaults) {
  auto cfg = parseConfig("", "user.yaml", defaults());
  ASSERT_TRUE(cfg);
  EXPECT_EQ(cfg->pipeline.pool_slots, defaults().pipeline.pool_slots);
}

TEST(Config, UnknownKeyNamesFileLineAndKey) {
  const std::string e = errorOf("pipeline:\n  pool_slots: 16\n  pool_slotz: 3\n");
  EXPECT_THAT(e, HasSubstr("user.yaml:3"));
  EXPECT_THAT(e, HasSubstr("unknown key 'pipeline.pool_slotz'"));
}

TEST(Config, CameraSectionParsesAndRejectsWhatTheDriverCannotDo) {
  auto cfg = parseConfig(
      "camera: /etc/lumaslam/cam0/camera.txt\n"
      "v4l2:\n  pixel_format: Y16\n  fps: 60\n  exposure: manual\n  exposure_us: 8000\n"
      "  gain: 12\n  max_reopen_attempts: 5\n",
      "user.yaml", defaults());
  ASSERT_TRUE(cfg) << cfg.error().message;
  EXPECT_EQ(cfg->camera, "/etc/lumaslam/cam0/camera.txt");
  EXPECT_EQ(cfg->v4l2.pixel_format, "Y16");
  EXPECT_DOUBLE_EQ(cfg->v4l2.fps, 60.0);
  EXPECT_EQ(cfg->v4l2.exposure, "manual");
  EXPECT_DOUBLE_EQ(cfg->v4l2.exposure_us, 8000.0);
  EXPECT_DOUBLE_EQ(cfg->v4l2.gain, 12.0);
  EXPECT_EQ(cfg->v4l2.max_reopen_attempts, 5);
  EXPECT_EQ(cfg->v4l2.buffers, defaults().v4l2.buffers);
  EXPECT_THAT(errorOf("v4l2:\n  pixel_format: MJPG\n"), HasSubstr("v4l2.pixel_format"));
  EXPECT_THAT(errorOf("v4l2:\n  buffers: 1\n"), HasSubstr("v4l2.buffers"));
  EXPECT_THAT(errorOf("v4l2:\n  exposure: sometimes\n"), HasSubstr("v4l2.exposure"));
}

TEST(Config, TriggerSectionParsesAndNeedsALineWhenOn) {
  EXPECT_EQ(defaults().trigger.mode, "off");
  EXPECT_EQ(defaults().threads.trigger.policy, SchedPolicy::Fifo);
  // The GPIO thread outranks the frame path's (its cadence is the camera's exposure timing).
  EXPECT_GT(defaults().threads.trigger.priority, defaults().threads.source.priority);
  auto cfg = parseConfig(
      "trigger:\n  mode: strobe\n  chip: gpiochip1\n  line: 3\n  edge: falling\n"
      "  offset_us: -2500\n  window_us: 800\n",
      "user.yaml", defaults());
  ASSERT_TRUE(cfg) << cfg.error().message;
  EXPECT_EQ(cfg->trigger.mode, "strobe");
  EXPECT_EQ(cfg->trigger.chip, "gpiochip1");
  EXPECT_EQ(cfg->trigger.line, "3");
  EXPECT_EQ(cfg->trigger.edge, "falling");
  EXPECT_EQ(cfg->trigger.offset_us, -2500);
  EXPECT_EQ(cfg->trigger.window_us, 800);
  EXPECT_THAT(errorOf("trigger:\n  mode: trigger\n"), HasSubstr("'trigger.line'"));
  EXPECT_THAT(errorOf("trigger:\n  mode: sometimes\n"), HasSubstr("trigger.mode"));
  EXPECT_THAT(errorOf("trigger:\n  line: x\n  window_us: 0\n"), HasSubstr("trigger.window_us"));
}

TEST(Config, UnknownTopLevelSection) {
  EXPECT_THAT(errorOf("trackin:\n  x: 1\n"), HasSubstr("unknown key 'trackin'"));
}

TEST(Config, WrongTypeNamesValueAndExpectation) {
  const std::string e = errorOf("pipeline:\n  ring_capacity: eight\n");
  EXPECT_THAT(e, HasSubstr("user.yaml:2"));
  EXPECT_THAT(e, HasSubstr("pipeline.ring_capacity"));
  EXPECT_THAT(e, HasSubstr("expected an integer"));
  EXPECT_THAT(e, HasSubstr("'eight'"));
}

TEST(Config, OutOfRange) {
  EXPECT_THAT(errorOf("threads:\n  tracking: { priority: 80 }\n"),
              HasSubstr("threads.tracking.priority': expected an integer in [0, 49], got 80"));
}

TEST(Config, BadChoiceListsOptions) {
  const std::string e = errorOf("photometric:\n  mode: magic\n");
  EXPECT_THAT(e, HasSubstr("'auto', 'file', 'off', 'online'"));
  EXPECT_THAT(e, HasSubstr("'magic'"));
}

TEST(Config, RingCapacityMustBePowerOfTwo) {
  EXPECT_THAT(errorOf("pipeline:\n  ring_capacity: 6\n  pool_slots: 64\n"),
              HasSubstr("power of two"));
}

TEST(Config, PoolMustHoldFullRings) {
  EXPECT_THAT(errorOf("pipeline:\n  ring_capacity: 64\n  pool_slots: 16\n"),
              HasSubstr("at least 2 * ring_capacity + 4"));
}

TEST(Config, ValidationMissesMustLeaveGoodPairsAndWeightingIsAChoice) {
  auto cfg = parseConfig(
      "photometric:\n  validation_pairs: 10\n  validation_misses: 3\n  vignette_pairs: 60\n"
      "  vignette_weighting: uniform\n  vignette_refine: shift\n",
      "user.yaml", defaults());
  ASSERT_TRUE(cfg) << cfg.error().message;
  EXPECT_EQ(cfg->calibration.validation_misses, 3);
  EXPECT_EQ(cfg->calibration.vignette_pairs, 60);
  EXPECT_FALSE(cfg->calibration.vignette_weight_by_noise);
  EXPECT_TRUE(defaults().calibration.vignette_weight_by_noise);
  EXPECT_FALSE(cfg->calibration.vignette_refine_similarity);
  EXPECT_TRUE(defaults().calibration.vignette_refine_similarity);
  EXPECT_THAT(errorOf("photometric:\n  validation_pairs: 10\n  validation_misses: 10\n"),
              HasSubstr("'photometric.validation_misses': expected less than "
                        "photometric.validation_pairs (10), got 10"));
  EXPECT_THAT(errorOf("photometric:\n  vignette_weighting: median\n"),
              HasSubstr("'noise', 'uniform'"));
  EXPECT_THAT(errorOf("photometric:\n  vignette_refine: affine\n"),
              HasSubstr("'similarity', 'shift'"));
}

TEST(Config, ResponseStoreIsAChoice) {
  auto cfg = parseConfig("photometric:\n  response_store: fifo\n", "user.yaml", defaults());
  ASSERT_TRUE(cfg) << cfg.error().message;
  EXPECT_FALSE(cfg->calibration.response_store_by_coverage);
  EXPECT_TRUE(defaults().calibration.response_store_by_coverage);
  EXPECT_THAT(errorOf("photometric:\n  response_store: newest\n"), HasSubstr("'coverage', 'fifo'"));
}

TEST(Config, VignetteMaxRatioIsAutoZeroOrAtLeastOne) {
  EXPECT_DOUBLE_EQ(defaults().calibration.vignette_max_ratio, -1.0);  // auto
  auto cfg = parseConfig("photometric:\n  vignette_max_ratio: 0\n", "user.yaml", defaults());
  ASSERT_TRUE(cfg) << cfg.error().message;
  EXPECT_DOUBLE_EQ(cfg->calibration.vignette_max_ratio, 0.0);
  cfg = parseConfig("photometric:\n  vignette_max_ratio: 2\n", "user.yaml", defaults());
  ASSERT_TRUE(cfg) << cfg.error().message;
  EXPECT_DOUBLE_EQ(cfg->calibration.vignette_max_ratio, 2.0);
  EXPECT_THAT(errorOf("photometric:\n  vignette_max_ratio: 0.7\n"),
              HasSubstr("expected auto, 0 (off) or a number in [1, 1000]"));
}

TEST(Config, ExposureControlSection) {
  const AppConfig d = defaults();
  EXPECT_FALSE(d.exposure_control.lumaslam);
  EXPECT_DOUBLE_EQ(d.exposure_control.sweep_octaves, 3.0);
  EXPECT_DOUBLE_EQ(d.exposure_control.sweep_period_s, 8.0);
  EXPECT_EQ(d.exposure_control.sweep_steps, 8);
  auto cfg = parseConfig(
      "exposure_control:\n  mode: lumaslam\n  target_mean: 90\n  max_us: 20000\n"
      "  sweep_octaves: 2\n  sweep_steps: 0\n",
      "user.yaml", d);
  ASSERT_TRUE(cfg) << cfg.error().message;
  EXPECT_TRUE(cfg->exposure_control.lumaslam);
  EXPECT_DOUBLE_EQ(cfg->exposure_control.target_mean, 90.0);
  EXPECT_DOUBLE_EQ(cfg->exposure_control.max_us, 20000.0);
  EXPECT_DOUBLE_EQ(cfg->exposure_control.sweep_octaves, 2.0);
  EXPECT_EQ(cfg->exposure_control.sweep_steps, 0);
  EXPECT_THAT(errorOf("exposure_control:\n  mode: auto\n"), HasSubstr("'camera', 'lumaslam'"));
  EXPECT_THAT(errorOf("exposure_control:\n  sweep_period: 4\n"), HasSubstr("sweep_period"));
}

TEST(Config, MalformedYamlNamesLine) {
  const std::string e = errorOf("pipeline:\n  pool_slots: [1, 2\n");
  EXPECT_THAT(e, HasSubstr("not valid YAML"));
  EXPECT_THAT(e, HasSubstr("user.yaml:"));
}

TEST(Config, SectionThatIsNotAMapping) {
  EXPECT_THAT(errorOf("pipeline: 5\n"), HasSubstr("expected a mapping"));
}

TEST(Config, MissingFileIsUsageError) {
  auto cfg = loadConfig("/nonexistent/lumaslam.yaml");
  ASSERT_FALSE(cfg);
  EXPECT_EQ(cfg.error().kind, ErrorKind::Usage);
  EXPECT_THAT(cfg.error().message, HasSubstr("/nonexistent/lumaslam.yaml: cannot open"));
}

}  // namespace
}  // namespace lumaslam::app
