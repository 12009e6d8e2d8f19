// Where tests find the team's real robot logs (../shared/data beside the checkout; never copied
// into the repository). Tests that need them skip with a message when they are absent.
#pragma once

#include <cstdlib>
#include <string>

#ifndef TOPO_EM_DEFAULT_DATA_DIR
#error "TOPO_EM_DEFAULT_DATA_DIR is set by CMakeLists.txt for every test linked with topo_em_test_main"
#endif

namespace topo_em {
namespace test {

/// $TOPO_EM_DATA_DIR, else <checkout>/../shared/data as CMake resolved it from the checkout's
/// real path (the workspace reaches the sources through symlinks).
inline std::string sharedDataDir() {
  if (const char* env = std::getenv("TOPO_EM_DATA_DIR")) return env;
  return TOPO_EM_DEFAULT_DATA_DIR;
}

}  // namespace test
}  // namespace topo_em
