#pragma once
// Helpers for the io tests: a temporary directory and file writing.

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <string_view>

#include <gtest/gtest.h>

namespace lumaslam::io::test {

// Thread-safety: thread-bound. Removes the directory and everything in it on destruction.
class TempDir {
 public:
  TempDir() {
    std::string tmpl = (std::filesystem::temp_directory_path() / "lumaslam_io_XXXXXX").string();
    if (::mkdtemp(tmpl.data()) == nullptr) {
      ADD_FAILURE() << "mkdtemp failed";
    }
    path_ = tmpl;
  }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  TempDir(TempDir&&) = delete;
  TempDir& operator=(TempDir&&) = delete;
  ~TempDir() {
    std::error_code ec;
    std::filesystem::remove_all(path_, ec);
  }
  [[nodiscard]] const std::string& path() const { return path_; }
  [[nodiscard]] std::string file(std::string_view name) const {
    return path_ + "/" + std::string(name);
  }

 private:
  std::string path_;
};

inline void writeText(const std::string& path, std::string_view text) {
  std::filesystem::create_directories(std::filesystem::path(path).parent_path());
  std::ofstream out(path, std::ios::binary);
  out << text;
  ASSERT_TRUE(out.good()) << path;
}

inline std::string readAll(const std::string& path) {
  // Not istreambuf_iterator: GCC 12's -Wnull-dereference misfires on it.
  std::ifstream in(path, std::ios::binary);
  std::ostringstream ss;
  ss << in.rdbuf();
  return std::move(ss).str();
}

inline std::string sharedData(std::string_view rel) {
  return std::string(LUMASLAM_SHARED_DATA_DIR) + "/" + std::string(rel);
}

// Files in the temp dir whose name contains ".tmp." (left-over atomic-write temp files).
inline int countTempFiles(const std::string& dir) {
  int n = 0;
  for (const auto& e : std::filesystem::directory_iterator(dir)) {
    if (e.path().filename().string().find(".tmp.") != std::string::npos) {
      ++n;
    }
  }
  return n;
}

}  // namespace lumaslam::io::test

// Skips (never passes) a test whose real data is not there.
#define LUMASLAM_REQUIRE_SHARED_FILE(path)                                     \
  do {                                                                         \
    if (!std::filesystem::exists(path)) {                                      \
      GTEST_SKIP() << "shared test data not found: " << (path)                 \
                   << " (expected /work/shared/data next to the source tree)"; \
    }                                                                          \
  } while (false)
