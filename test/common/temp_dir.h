#pragma once
// A per-test temporary folder, removed with everything in it when the test ends.
#include <gtest/gtest.h>
#include <unistd.h>

#include <atomic>
#include <filesystem>
#include <string>

namespace mrio::test {

class TempDir {
 public:
  explicit TempDir(const std::string& prefix = "mrio_test") {
    static std::atomic<int> counter{0};
    path_ = std::filesystem::temp_directory_path() /
            (prefix + "_" + std::to_string(::getpid()) + "_" + std::to_string(counter++));
    std::filesystem::create_directories(path_);
  }
  ~TempDir() {
    std::error_code ec;
    std::filesystem::remove_all(path_, ec);
  }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  std::string file(const std::string& name) const { return (path_ / name).string(); }
  const std::filesystem::path& path() const { return path_; }

 private:
  std::filesystem::path path_;
};

/// A file path named after the running test and `name`, in one folder per test process that is
/// removed when the process exits, so that a test's files do not pile up in /tmp run after run.
inline std::string testFilePath(const std::string& name) {
  static const TempDir dir("mrio_test_files");
  const ::testing::TestInfo* info = ::testing::UnitTest::GetInstance()->current_test_info();
  return dir.file(std::string(info->test_suite_name()) + "_" + info->name() + "_" + name);
}

}  // namespace mrio::test
