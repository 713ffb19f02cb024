#pragma once
// Locating ../shared (real recordings, paper). Tests skip with a clear message when it is absent
// on a user's machine; in CI it is always present.
#include <cstdlib>
#include <filesystem>
#include <string>

namespace mrio::test {

inline std::string sharedDir() {
  if (const char* env = std::getenv("MRIO_SHARED_DIR"); env && *env) return env;
#ifdef MRIO_SHARED_DIR_DEFAULT
  return MRIO_SHARED_DIR_DEFAULT;
#else
  return "../shared";
#endif
}

inline std::string sharedFile(const std::string& relative) {
  return (std::filesystem::path(sharedDir()) / relative).string();
}

inline std::string demoBag() { return sharedFile("data/ti_mmwave_demo/ti_mmwave_rospkg_demo.bag"); }

inline std::string sourceFile(const std::string& relative) {
  return (std::filesystem::path(MRIO_SOURCE_DIR) / relative).string();
}

}  // namespace mrio::test

#define MRIO_SKIP_WITHOUT(path)                                      \
  do {                                                               \
    if (!std::filesystem::exists(path))                              \
      GTEST_SKIP() << "shared data not found at " << (path)          \
                   << " (set MRIO_SHARED_DIR to the shared folder)"; \
  } while (0)
