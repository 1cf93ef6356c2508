#include "eval/inputs.h"

#include <filesystem>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "io/photometric_files.h"
#include "test_util.h"

namespace lumaslam::eval {
namespace {

using ::testing::HasSubstr;

constexpr const char* kTum =
    "# t tx ty tz qx qy qz qw\n"
    "1305031102.175304 1 2 3 0 0 0 1\n"
    "1305031102.211214 1.1 2 3 0 0 0 1\n";
constexpr const char* kKitti =
    "1 0 0 0 0 1 0 0 0 0 1 0\n"
    "1 0 0 1 0 1 0 0 0 0 1 0.5\n";
constexpr const char* kEuroc =
    "#timestamp [ns],p_RS_R_x [m],p_RS_R_y [m],p_RS_R_z [m],q_RS_w [],q_RS_x [],q_RS_y [],"
    "q_RS_z []\n"
    "1403715273262142976,1,2,3,1,0,0,0\n"
    "1403715273312142976,1,2,3.5,1,0,0,0\n";

TEST(DetectFormat, FromTheFirstDataLine) {
  EXPECT_EQ(detectTrajectoryFormat(kTum, "a"), TrajectoryFormat::Tum);
  EXPECT_EQ(detectTrajectoryFormat(kKitti, "a"), TrajectoryFormat::Kitti);
  EXPECT_EQ(detectTrajectoryFormat(kEuroc, "a"), TrajectoryFormat::Euroc);
  auto bad = detectTrajectoryFormat("# c\n\n1 2 3 4 5\n", "x.txt");
  ASSERT_FALSE(bad);
  EXPECT_EQ(bad.error().kind, ErrorKind::Input);
  EXPECT_THAT(bad.error().message, HasSubstr("x.txt:3:"));
  EXPECT_THAT(bad.error().message, HasSubstr("5 columns"));
  auto empty = detectTrajectoryFormat("# only a comment\n", "e.txt");
  ASSERT_FALSE(empty);
  EXPECT_THAT(empty.error().message, HasSubstr("e.txt"));
}

TEST(LoadTrajectory, FilesOfEveryFormat) {
  test::TempDir dir;
  test::writeText(dir.file("tum.txt"), kTum);
  test::writeText(dir.file("kitti.txt"), kKitti);
  test::writeText(dir.file("times.txt"), "0.5\n0.6\n");
  test::writeText(dir.file("euroc.csv"), kEuroc);

  auto tum = loadTrajectory(dir.file("tum.txt"));
  ASSERT_TRUE(tum) << tum.error().message;
  EXPECT_EQ(tum->format, TrajectoryFormat::Tum);
  EXPECT_EQ(tum->source, TrajectorySource::File);
  ASSERT_EQ(tum->poses.size(), 2U);
  EXPECT_EQ(tum->poses[0].t_ns, 1305031102175304000LL);  // exact to the nanosecond
  EXPECT_THAT(tum->description(), HasSubstr("TUM"));

  auto kitti = loadTrajectory(dir.file("kitti.txt"));
  ASSERT_TRUE(kitti);
  EXPECT_EQ(kitti->format, TrajectoryFormat::Kitti);
  EXPECT_EQ(kitti->poses[1].t_ns, 1'000'000'000LL);  // t = index seconds
  EXPECT_EQ(kitti->poses[1].t, Eigen::Vector3d(1, 0, 0.5));
  auto timed = loadTrajectory(dir.file("kitti.txt"), dir.file("times.txt"));
  ASSERT_TRUE(timed) << timed.error().message;
  EXPECT_EQ(timed->poses[1].t_ns, 600'000'000LL);
  EXPECT_THAT(timed->description(), HasSubstr("times from"));

  auto euroc = loadTrajectory(dir.file("euroc.csv"));
  ASSERT_TRUE(euroc);
  EXPECT_EQ(euroc->format, TrajectoryFormat::Euroc);
  EXPECT_EQ(euroc->poses[1].t.z(), 3.5);
}

TEST(LoadTrajectory, Folders) {
  test::TempDir dir;
  test::writeText(dir.file("seq/groundtruth.txt"), kTum);
  test::writeText(dir.file("seq/times.txt"), "0 1.0 10\n");
  auto seq = loadTrajectory(dir.file("seq"));
  ASSERT_TRUE(seq) << seq.error().message;
  EXPECT_EQ(seq->source, TrajectorySource::TumMonoVoFolder);
  EXPECT_EQ(seq->file, dir.file("seq/groundtruth.txt"));

  test::writeText(dir.file("V1/mav0/state_groundtruth_estimate0/data.csv"), kEuroc);
  auto euroc = loadTrajectory(dir.file("V1"));
  ASSERT_TRUE(euroc) << euroc.error().message;
  EXPECT_EQ(euroc->source, TrajectorySource::EurocFolder);
  EXPECT_EQ(euroc->format, TrajectoryFormat::Euroc);

  std::filesystem::create_directories(dir.file("empty"));
  auto none = loadTrajectory(dir.file("empty"));
  ASSERT_FALSE(none);
  EXPECT_EQ(none.error().kind, ErrorKind::Input);
  EXPECT_THAT(none.error().message, HasSubstr("groundtruth.txt"));
}

TEST(LoadTrajectory, ErrorsNameTheFile) {
  test::TempDir dir;
  auto missing = loadTrajectory(dir.file("nope.txt"));
  ASSERT_FALSE(missing);
  EXPECT_EQ(missing.error().kind, ErrorKind::Input);
  EXPECT_THAT(missing.error().message, HasSubstr(dir.file("nope.txt")));

  test::writeText(dir.file("bad.txt"), "1.0 1 2 3 0 0 0 1\n2.0 1 2 x 0 0 0 1\n");
  auto bad = loadTrajectory(dir.file("bad.txt"));
  ASSERT_FALSE(bad);
  EXPECT_EQ(bad.error().kind, ErrorKind::Input);
  EXPECT_THAT(bad.error().message, HasSubstr(dir.file("bad.txt") + ":2"));

  test::writeText(dir.file("tum.txt"), kTum);
  test::writeText(dir.file("times.txt"), "0\n1\n");
  auto times_for_tum = loadTrajectory(dir.file("tum.txt"), dir.file("times.txt"));
  ASSERT_FALSE(times_for_tum);
  EXPECT_EQ(times_for_tum.error().kind, ErrorKind::Usage);

  test::writeText(dir.file("kitti.txt"), kKitti);
  auto missing_times = loadTrajectory(dir.file("kitti.txt"), dir.file("no_times.txt"));
  ASSERT_FALSE(missing_times);
  EXPECT_THAT(missing_times.error().message, HasSubstr("no_times.txt"));
}

TEST(ExposuresFile, TwoOrThreeColumns) {
  auto three = parseExposuresFile("# id t e\n0 1.0 10\n1 1.5 12.5\n", "e.txt");
  ASSERT_TRUE(three) << three.error().message;
  ASSERT_EQ(three->t_ns.size(), 2U);
  EXPECT_EQ(three->t_ns[1], 1'500'000'000LL);
  EXPECT_DOUBLE_EQ(three->exposure_ms[1], 12.5);
  auto two = parseExposuresFile("1.0 10\n1.5 12.5\n", "e.txt");
  ASSERT_TRUE(two);
  EXPECT_DOUBLE_EQ(two->exposure_ms[0], 10.0);

  auto mixed = parseExposuresFile("0 1.0 10\n1.5 12.5\n", "e.txt");
  ASSERT_FALSE(mixed);
  EXPECT_THAT(mixed.error().message, HasSubstr("e.txt:2"));
  auto negative = parseExposuresFile("1.0 -3\n", "e.txt");
  ASSERT_FALSE(negative);
  EXPECT_THAT(negative.error().message, HasSubstr("e.txt:1"));
  EXPECT_FALSE(parseExposuresFile("1.0 3\n0.5 3\n", "e.txt"));  // not increasing
  EXPECT_FALSE(parseExposuresFile("\n", "e.txt"));
}

io::InverseResponse linearCurve() {
  io::InverseResponse g{};
  for (std::size_t k = 0; k < g.size(); ++k) {
    g[k] = static_cast<float>(k);
  }
  return g;
}

TEST(PhotometricFolders, LoadWhatIsThere) {
  test::TempDir dir;
  ImageF32 v(8, 6);
  v.fill(0.5F);
  v(0, 0) = 1.0F;
  ASSERT_TRUE(io::writePcalib(dir.file("pcalib.txt"), linearCurve()));
  ASSERT_TRUE(io::writeVignette(dir.file("vignette.png"), v.view()));
  test::writeText(dir.file("times.txt"), "0 1.0 10\n1 1.5 12\n");
  auto truth = loadPhotometricTruth(dir.path());
  ASSERT_TRUE(truth) << truth.error().message;
  ASSERT_TRUE(truth->response);
  ASSERT_TRUE(truth->vignette);
  EXPECT_EQ(truth->vignette->width(), 8);
  EXPECT_NEAR((*truth->vignette)(1, 1), 0.5F, 1e-4F);
  ASSERT_TRUE(truth->exposures);
  EXPECT_EQ(truth->exposures->exposure_ms.size(), 2U);

  test::TempDir calib;
  auto nothing = loadPhotometricEstimate(calib.path());
  ASSERT_FALSE(nothing);
  EXPECT_EQ(nothing.error().kind, ErrorKind::Input);
  test::writeText(calib.file("exposures.txt"), "1.0 5\n1.5 6\n");
  auto est = loadPhotometricEstimate(calib.path());
  ASSERT_TRUE(est) << est.error().message;
  EXPECT_FALSE(est->response);
  ASSERT_TRUE(est->exposures);

  EXPECT_EQ(est->observed_lo, -1);  // no calibration.json
  test::writeText(calib.file("calibration.json"),
                  R"({"response": {"model": "emor", "observed_levels": [12, 171]},
                      "vignette": {"v1": -0.3, "observed_radius": 0.78}})");
  auto seen = loadPhotometricEstimate(calib.path());
  ASSERT_TRUE(seen) << seen.error().message;
  EXPECT_EQ(seen->observed_lo, 12);
  EXPECT_EQ(seen->observed_hi, 171);
  EXPECT_DOUBLE_EQ(seen->observed_radius, 0.78);
  test::writeText(calib.file("calibration.json"), R"({"response": {"observed_levels": null}})");
  auto unknown = loadPhotometricEstimate(calib.path());
  ASSERT_TRUE(unknown) << unknown.error().message;
  EXPECT_EQ(unknown->observed_lo, -1);
  EXPECT_LT(unknown->observed_radius, 0.0);
  for (const char* broken : {R"({"response": {"observed_levels": [171, 12]}})",
                             R"({"response": {"observed_levels": [0, 300]}})",
                             R"({"response": {"observed_levels": "12-171"}})",
                             R"({"vignette": {"observed_radius": 1.5}})",
                             R"({"vignette": {"observed_radius": "far"}})", "{not json"}) {
    test::writeText(calib.file("calibration.json"), broken);
    auto b = loadPhotometricEstimate(calib.path());
    ASSERT_FALSE(b) << broken;
    EXPECT_THAT(b.error().message, HasSubstr("calibration.json")) << broken;
  }
  std::filesystem::remove(calib.file("calibration.json"));

  test::writeText(calib.file("pcalib.txt"), "1 2 3\n");
  auto bad = loadPhotometricEstimate(calib.path());
  ASSERT_FALSE(bad);
  EXPECT_THAT(bad.error().message, HasSubstr("pcalib.txt"));
  EXPECT_FALSE(loadPhotometricEstimate(calib.file("missing")));
}

}  // namespace
}  // namespace lumaslam::eval
