// Scheduling of a background thread (the mapper's re-fit thread) below the threads whose
// callbacks make a latency (features and localizer: scan -> State). Linux only; ROS-free.
//
// Why SCHED_IDLE is the default: a SCHED_IDLE thread is preempted at once by any waking
// non-idle thread; the fair scheduler need not preempt a running nice-10 thread when a nice-0
// callback thread wakes on its core. Measured with the pipeline benchmark (README): at nice 10,
// 19-20 of 1150 States over 2 ms in 120 s (p99 2.5 ms); under SCHED_IDLE 1-5 (p99 0.89-1.05 ms).
// SCHED_IDLE does not starve outright: it keeps a fair-share weight of 3 (nice 19 has 15,
// nice 0 1024), so where nice-0 work saturates the cores a re-fit runs at about 0.3 % of a core
// and the mapper falls behind (its diagnostics then warn).
#pragma once

#include <pthread.h>
#include <sched.h>
#include <sys/resource.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <string>

namespace topo_em::core {

struct WorkerPriority {
  /// "idle": SCHED_IDLE (nice does not apply); "normal": SCHED_OTHER at `nice`.
  std::string policy = "idle";
  int nice = 10;  ///< [-20, 19]; below 0 needs CAP_SYS_NICE

  std::string validate() const {
    if (policy != "idle" && policy != "normal")
      return "worker_policy must be 'idle' or 'normal' (got '" + policy + "')";
    if (nice < -20 || nice > 19) return "worker_nice must be in [-20, 19] (got " + std::to_string(nice) + ")";
    return "";
  }
};

/// Applies `p` to the calling thread. Returns "" or why it could not (the thread then keeps
/// what it had, except that a refused SCHED_IDLE falls back to "normal" at p.nice).
inline std::string applyToThisThread(const WorkerPriority& p) {
  const auto tid = static_cast<id_t>(syscall(SYS_gettid));  // Linux nice is per thread
  std::string problem;
  if (p.policy == "idle") {
    sched_param param{};
    param.sched_priority = 0;
    const int rc = pthread_setschedparam(pthread_self(), SCHED_IDLE, &param);
    if (rc == 0) return "";
    problem = std::string("SCHED_IDLE refused (") + std::strerror(rc) + "), running at nice " + std::to_string(p.nice);
  }
  if (p.nice != 0 && setpriority(PRIO_PROCESS, tid, p.nice) != 0) {
    if (!problem.empty()) problem += "; ";
    problem += "nice " + std::to_string(p.nice) + " refused: " + std::strerror(errno);
  }
  return problem;
}

/// What the calling thread runs at: "SCHED_IDLE", "nice 10", or another policy's name.
inline std::string describeThisThread() {
  int policy = 0;
  sched_param param{};
  if (pthread_getschedparam(pthread_self(), &policy, &param) != 0) return "unknown";
  if (policy == SCHED_IDLE) return "SCHED_IDLE";
  if (policy == SCHED_FIFO) return "SCHED_FIFO " + std::to_string(param.sched_priority);
  if (policy == SCHED_RR) return "SCHED_RR " + std::to_string(param.sched_priority);
  if (policy == SCHED_BATCH) return "SCHED_BATCH";
  errno = 0;
  const int nice = getpriority(PRIO_PROCESS, static_cast<id_t>(syscall(SYS_gettid)));
  return errno == 0 ? "nice " + std::to_string(nice) : "unknown";
}

}  // namespace topo_em::core
