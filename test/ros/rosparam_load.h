// `rosparam load FILE NS` for the rostest gtests, as <rosparam command="load"> does (PyYAML's
// typing, as roslaunch's): a test failure when it fails. Header-only; needs gtest.
#pragma once

#include <cstdlib>
#include <string>

#include <gtest/gtest.h>

namespace topo_em {
namespace test {

inline void rosparamLoadFile(const std::string& file, const std::string& ns) {
  const std::string cmd = "rosparam load '" + file + "' '" + ns + "'";
  ASSERT_EQ(std::system(cmd.c_str()), 0) << cmd;
}

}  // namespace test
}  // namespace topo_em
