#include "io/atomic_file.h"

#include <filesystem>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "test_util.h"

namespace lumaslam::io {
namespace {

using ::testing::HasSubstr;

TEST(AtomicFile, WritesAndReplaces) {
  test::TempDir dir;
  const std::string path = dir.file("out.txt");
  ASSERT_TRUE(writeFileAtomic(path, "first"));
  EXPECT_EQ(test::readAll(path), "first");
  ASSERT_TRUE(writeFileAtomic(path, "second, longer"));
  EXPECT_EQ(test::readAll(path), "second, longer");
  EXPECT_EQ(test::countTempFiles(dir.path()), 0);
}

TEST(AtomicFile, WritesEmptyAndBinary) {
  test::TempDir dir;
  const std::string path = dir.file("bin");
  const std::string bytes("a\0b\xff", 4);
  ASSERT_TRUE(writeFileAtomic(path, bytes));
  EXPECT_EQ(test::readAll(path), bytes);
  ASSERT_TRUE(writeFileAtomic(path, ""));
  EXPECT_EQ(std::filesystem::file_size(path), 0U);
}

TEST(AtomicFile, StreamingCommit) {
  test::TempDir dir;
  const std::string path = dir.file("stream.txt");
  auto w = AtomicFileWriter::open(path);
  ASSERT_TRUE(w) << w.error().message;
  EXPECT_THAT(w->tempPath(), HasSubstr("stream.txt.tmp."));
  std::string expected;
  for (int i = 0; i < 50000; ++i) {  // more than the 64 KiB buffer
    w->stream() << i << '\n';
    expected += std::to_string(i) + "\n";
  }
  EXPECT_TRUE(std::filesystem::exists(w->tempPath()));
  EXPECT_FALSE(std::filesystem::exists(path)) << "target must not appear before commit";
  ASSERT_TRUE(w->commit());
  EXPECT_EQ(test::readAll(path), expected);
  EXPECT_EQ(test::countTempFiles(dir.path()), 0);
}

TEST(AtomicFile, UncommittedWriterLeavesTargetUntouched) {
  test::TempDir dir;
  const std::string path = dir.file("keep.txt");
  ASSERT_TRUE(writeFileAtomic(path, "old"));
  {
    auto w = AtomicFileWriter::open(path);
    ASSERT_TRUE(w);
    w->stream() << "half-written new content";
  }  // destroyed without commit
  EXPECT_EQ(test::readAll(path), "old");
  EXPECT_EQ(test::countTempFiles(dir.path()), 0);
}

TEST(AtomicFile, MovedWriterStillCommits) {
  test::TempDir dir;
  const std::string path = dir.file("moved.txt");
  auto w = AtomicFileWriter::open(path);
  ASSERT_TRUE(w);
  AtomicFileWriter moved = std::move(*w);
  moved.write("abc");
  ASSERT_TRUE(moved.commit());
  EXPECT_EQ(test::readAll(path), "abc");
  EXPECT_FALSE(moved.commit()) << "a second commit is a bug and must fail";
}

TEST(AtomicFile, MissingDirectoryNamesPathAndReason) {
  test::TempDir dir;
  const std::string path = dir.file("no/such/dir/out.txt");
  auto r = writeFileAtomic(path, "x");
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().kind, ErrorKind::Usage);
  EXPECT_THAT(r.error().message, HasSubstr(path));
  EXPECT_THAT(r.error().message, HasSubstr("No such file or directory"));
}

TEST(AtomicFile, TargetIsADirectory) {
  test::TempDir dir;
  std::filesystem::create_directory(dir.file("d"));
  auto r = writeFileAtomic(dir.file("d"), "x");
  ASSERT_FALSE(r);
  EXPECT_THAT(r.error().message, HasSubstr(dir.file("d")));
  EXPECT_EQ(test::countTempFiles(dir.path()), 0);
}

}  // namespace
}  // namespace lumaslam::io
