// The checkout's files for tests that read them (launch/config/*.yaml): where the checkout is,
// and a file's text. Header-only; needs gtest and the offline tool's readTextFile.
#pragma once

#include <filesystem>
#include <string>

#include <gtest/gtest.h>

#include "topo_em/tools/offline_pipeline.h"

namespace topo_em {
namespace test {

/// The checkout this header was compiled from: the parent of its directory (__FILE__ may be
/// spelt <repo>/test/core/../repo_files.h, or through the workspace's links).
inline std::string repoDir() {
  const std::filesystem::path dir = std::filesystem::path(__FILE__).parent_path();
  std::string repo = (dir.empty() ? std::filesystem::path("..") : (dir / "..").lexically_normal()).string();
  if (repo.size() > 1 && repo.back() == '/') repo.pop_back();  // lexically_normal keeps "a/b/" of "a/b/c/.."
  return repo;
}

/// The text of `path`; a test failure (and "") when it cannot be read.
inline std::string readFile(const std::string& path) {
  std::string text, error;
  EXPECT_TRUE(tools::readTextFile(path, &text, &error)) << error;
  return text;
}

}  // namespace test
}  // namespace topo_em
