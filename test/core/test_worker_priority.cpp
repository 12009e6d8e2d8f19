// core::WorkerPriority: the mapper's re-fit thread scheduling, applied to real threads.
#include "topo_em/core/worker_priority.h"

#include <string>
#include <thread>

#include <gtest/gtest.h>

namespace topo_em::core {
namespace {

// Runs p on a fresh thread (scheduling is per thread) and returns (problem, what it runs at).
std::pair<std::string, std::string> onThread(const WorkerPriority& p) {
  std::pair<std::string, std::string> out;
  std::thread t([&] {
    out.first = applyToThisThread(p);
    out.second = describeThisThread();
  });
  t.join();
  return out;
}

TEST(WorkerPriority, Validate) {
  EXPECT_EQ(WorkerPriority().validate(), "");
  WorkerPriority p;
  p.policy = "fifo";
  EXPECT_NE(p.validate().find("worker_policy"), std::string::npos);
  p.policy = "normal";
  p.nice = 20;
  EXPECT_NE(p.validate().find("worker_nice"), std::string::npos);
  p.nice = -21;
  EXPECT_NE(p.validate(), "");
  p.nice = -20;
  EXPECT_EQ(p.validate(), "");
}

TEST(WorkerPriority, IdleIsSchedIdle) {
  const auto [problem, running] = onThread(WorkerPriority());
  EXPECT_EQ(problem, "");
  EXPECT_EQ(running, "SCHED_IDLE");
}

TEST(WorkerPriority, NormalRunsAtItsNice) {
  WorkerPriority p;
  p.policy = "normal";
  p.nice = 19;  // raising nice needs no privilege
  const auto [problem, running] = onThread(p);
  EXPECT_EQ(problem, "");
  EXPECT_EQ(running, "nice 19");
}

TEST(WorkerPriority, OnlyTheCallingThreadChanges) {
  const std::string before = describeThisThread();
  onThread(WorkerPriority());
  EXPECT_EQ(describeThisThread(), before);
  EXPECT_NE(before, "SCHED_IDLE");
}

}  // namespace
}  // namespace topo_em::core
