#include "io/trajectory.h"

#include <cmath>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "test_util.h"

namespace lumaslam::io {
namespace {

using ::testing::HasSubstr;

Trajectory sampleTrajectory() {
  Trajectory poses;
  for (int i = 0; i < 20; ++i) {
    StampedPose p;
    p.t_ns = 1403715273262142976LL + 50'000'000LL * i + i;  // odd nanoseconds on purpose
    p.q = Eigen::Quaterniond(Eigen::AngleAxisd(0.1 * i, Eigen::Vector3d(1, 2, 3).normalized()));
    p.t = Eigen::Vector3d(0.1 * i, -0.2 * i + 1e-7, 3.0 + std::sin(i));
    poses.push_back(p);
  }
  return poses;
}

void expectSame(const Trajectory& a, const Trajectory& b, double tol) {
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(a[i].t_ns, b[i].t_ns) << i;
    EXPECT_NEAR((a[i].t - b[i].t).norm(), 0.0, tol) << i;
    EXPECT_NEAR(a[i].q.angularDistance(b[i].q), 0.0, tol) << i;
  }
}

template <typename T>
std::string errorOf(const Result<T>& r) {
  EXPECT_FALSE(r);
  return r ? "" : r.error().message;
}

TEST(TumTrajectory, RoundTripIsExact) {
  test::TempDir dir;
  const Trajectory in = sampleTrajectory();
  ASSERT_TRUE(writeTumTrajectory(dir.file("traj.txt"), in));
  auto out = readTumTrajectory(dir.file("traj.txt"));
  ASSERT_TRUE(out) << out.error().message;
  expectSame(in, *out, 1e-12);
  EXPECT_EQ((*out)[3].t, in[3].t);  // shortest round-trip decimals
}

TEST(TumTrajectory, QuaternionOrderIsXyzwAndNormalised) {
  auto r = parseTumTrajectory("1.0 1 2 3 0 0 2 0\n", "t.txt");  // qz = 2, qw = 0
  ASSERT_TRUE(r) << r.error().message;
  EXPECT_DOUBLE_EQ((*r)[0].q.z(), 1.0);
  EXPECT_DOUBLE_EQ((*r)[0].q.w(), 0.0);
  EXPECT_EQ((*r)[0].t, Eigen::Vector3d(1, 2, 3));
}

TEST(TumTrajectory, Errors) {
  EXPECT_THAT(errorOf(parseTumTrajectory("# c\n1.0 0 0 0 0 0 0 1\n2.0 0 0 0 0 0 1\n", "t.txt")),
              HasSubstr("t.txt:3: expected 8 columns 't tx ty tz qx qy qz qw', got 7"));
  EXPECT_THAT(errorOf(parseTumTrajectory("1.0 0 0 0 0 0 0 1\n1.0 0 0 0 0 0 0 1\n", "t.txt")),
              HasSubstr("t.txt:2: timestamp 1.000000000 s is not after the previous one"));
  EXPECT_THAT(errorOf(parseTumTrajectory("1.0 0 nan 0 0 0 0 1\n", "t.txt")),
              HasSubstr("t.txt:1: column 3 'nan' is not a finite number"));
  EXPECT_THAT(errorOf(parseTumTrajectory("1.0 0 0 0 0 0 0 inf\n", "t.txt")),
              HasSubstr("t.txt:1: column 8 'inf'"));
  EXPECT_THAT(errorOf(parseTumTrajectory("1.0 0 0 0 0 0 0 0\n", "t.txt")),
              HasSubstr("t.txt:1: quaternion has zero norm"));
  EXPECT_THAT(errorOf(parseTumTrajectory("x 0 0 0 0 0 0 1\n", "t.txt")),
              HasSubstr("t.txt:1: timestamp 'x' is not a number"));
}

TEST(TumTrajectory, WriterRefusesBadPoses) {
  test::TempDir dir;
  Trajectory t = sampleTrajectory();
  t[5].t.x() = std::nan("");
  EXPECT_FALSE(writeTumTrajectory(dir.file("a.txt"), t));
  t = sampleTrajectory();
  t[5].t_ns = t[4].t_ns;
  EXPECT_FALSE(writeTumTrajectory(dir.file("a.txt"), t));
  EXPECT_FALSE(std::filesystem::exists(dir.file("a.txt")));
}

TEST(KittiTrajectory, RoundTripWithAndWithoutTimes) {
  test::TempDir dir;
  const Trajectory in = sampleTrajectory();
  ASSERT_TRUE(writeKittiTrajectory(dir.file("k.txt"), in, dir.file("times.txt")));
  auto out = readKittiTrajectory(dir.file("k.txt"), dir.file("times.txt"));
  ASSERT_TRUE(out) << out.error().message;
  expectSame(in, *out, 1e-12);
  auto no_times = readKittiTrajectory(dir.file("k.txt"));
  ASSERT_TRUE(no_times);
  EXPECT_EQ((*no_times)[3].t_ns, 3'000'000'000);
}

TEST(KittiTrajectory, Errors) {
  EXPECT_THAT(errorOf(parseKittiTrajectory("1 0 0 0 0 1 0 0 0 0 1\n", "k.txt")),
              HasSubstr("k.txt:1: expected 12 columns"));
  EXPECT_THAT(
      errorOf(parseKittiTrajectory("1 0 0 0 0 1 0 0 0 0 1 0\n2 0 0 0 0 1 0 0 0 0 1 0\n", "k.txt")),
      HasSubstr("k.txt:2: the 3x3 part is not a rotation"));
  EXPECT_THAT(errorOf(parseKittiTrajectory("1 0 0 0 0 1 0 0 0 0 1 x\n", "k.txt")),
              HasSubstr("k.txt:1: column 12 'x' is not a finite number"));
  const std::string two = "1 0 0 0 0 1 0 0 0 0 1 0\n1 0 0 0 0 1 0 0 0 0 1 0\n";
  EXPECT_THAT(errorOf(parseKittiTrajectory(two, "k.txt", "0.0\n", "times.txt")),
              HasSubstr("k.txt:2: more poses than timestamps in times.txt (1)"));
  EXPECT_THAT(errorOf(parseKittiTrajectory(two, "k.txt", "0.0\n0.1\n0.2\n", "times.txt")),
              HasSubstr("times.txt: 3 timestamps for 2 poses"));
  EXPECT_THAT(errorOf(parseKittiTrajectory(two, "k.txt", "0.1\n0.1\n", "times.txt")),
              HasSubstr("times.txt:2: timestamp 0.1 s is not after the previous one"));
}

TEST(EurocTrajectory, RoundTripAndWFirst) {
  test::TempDir dir;
  const Trajectory in = sampleTrajectory();
  ASSERT_TRUE(writeEurocTrajectory(dir.file("data.csv"), in));
  EXPECT_THAT(test::readAll(dir.file("data.csv")), HasSubstr("#timestamp [ns],p_RS_R_x [m]"));
  auto out = readEurocTrajectory(dir.file("data.csv"));
  ASSERT_TRUE(out) << out.error().message;
  expectSame(in, *out, 1e-12);
  auto w_first = parseEurocTrajectory("#h\n100, 1, 2, 3, 0, 0, 0, 1\n", "gt.csv");
  ASSERT_TRUE(w_first);
  EXPECT_DOUBLE_EQ((*w_first)[0].q.w(), 0.0);
  EXPECT_DOUBLE_EQ((*w_first)[0].q.z(), 1.0);
}

TEST(EurocTrajectory, Errors) {
  EXPECT_THAT(errorOf(parseEurocTrajectory("#h\n1,0,0,0,1,0,0\n", "gt.csv")),
              HasSubstr("gt.csv:2: expected 8 columns"));
  EXPECT_THAT(errorOf(parseEurocTrajectory("2,0,0,0,1,0,0,0\n1,0,0,0,1,0,0,0\n", "gt.csv")),
              HasSubstr("gt.csv:2: timestamp 0.000000001 s is not after"));
  EXPECT_THAT(errorOf(parseEurocTrajectory("1.5,0,0,0,1,0,0,0\n", "gt.csv")),
              HasSubstr("gt.csv:1: timestamp '1.5' is not an integer"));
  auto seventeen = parseEurocTrajectory("1,0,0,0,1,0,0,0,0,0,0,0,0,0,0,0,0\n", "gt.csv");
  EXPECT_TRUE(seventeen);
}

struct RealFile {
  const char* rel;
  std::size_t count;
};

TEST(RealTrajectories, TumFiles) {
  const RealFile files[] = {
      {"trajectories/freiburg1_xyz-groundtruth.txt", 3000},
      {"trajectories/freiburg1_xyz-rgbdslam.txt", 788},
      {"trajectories/freiburg1_xyz-ORB_kf_mono.txt", 32},
      {"euroc_v101_static/groundtruth_V101_evo_tum.txt", 2895},
  };
  LUMASLAM_REQUIRE_SHARED_FILE(test::sharedData(files[0].rel));
  for (const auto& f : files) {
    auto t = readTumTrajectory(test::sharedData(f.rel));
    ASSERT_TRUE(t) << t.error().message;
    EXPECT_EQ(t->size(), f.count) << f.rel;
    for (const auto& p : *t) {
      EXPECT_NEAR(p.q.norm(), 1.0, 1e-12);
    }
  }
  auto gt = readTumTrajectory(test::sharedData("euroc_v101_static/groundtruth_V101_evo_tum.txt"));
  ASSERT_TRUE(gt);
  EXPECT_EQ(gt->front().t_ns, 1403715273262140000);  // "1403715273.26214", exact
  EXPECT_NEAR(gt->front().t.x(), 0.878895, 1e-12);
  EXPECT_NEAR(gt->front().q.w(), 0.069433, 1e-5);
}

TEST(RealTrajectories, KittiFiles) {
  const std::string gt_path = test::sharedData("trajectories/KITTI_00_gt.txt");
  LUMASLAM_REQUIRE_SHARED_FILE(gt_path);
  auto gt = readKittiTrajectory(gt_path, test::sharedData("trajectories/KITTI_00_gt_times.txt"));
  ASSERT_TRUE(gt) << gt.error().message;
  EXPECT_EQ(gt->size(), 4541U);
  EXPECT_EQ((*gt)[1].t_ns, 103'735'900);
  EXPECT_NEAR((*gt)[1].t.z(), 0.8586941, 1e-12);
  auto orb = readKittiTrajectory(test::sharedData("trajectories/KITTI_00_ORB.txt"));
  ASSERT_TRUE(orb) << orb.error().message;
  EXPECT_EQ(orb->size(), 4541U);
}

}  // namespace
}  // namespace lumaslam::io
