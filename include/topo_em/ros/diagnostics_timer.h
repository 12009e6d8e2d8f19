// The nodelets' /diagnostics publication: one wall timer per nodelet.
#pragma once

#include <exception>
#include <string>

#include <diagnostic_updater/diagnostic_updater.h>
#include <ros/ros.h>

namespace topo_em {

/// A 1 s wall timer that publishes `updater`'s status with force_update(). Not ROS time and
/// Updater::update(): update() waits for ROS time to pass its next period, so after a bag loop
/// (time back) or with the clock paused it would publish nothing. No exception leaves the
/// callback (logged, throttled, with `who`). `updater` must outlive the timer.
inline ros::WallTimer startDiagnosticsTimer(ros::NodeHandle& nh, diagnostic_updater::Updater* updater,
                                            const std::string& who) {
  return nh.createWallTimer(ros::WallDuration(1.0), [updater, who](const ros::WallTimerEvent&) {
    try {
      updater->force_update();
    } catch (const std::exception& e) {
      ROS_ERROR_THROTTLE(5.0, "%s: diagnostics: %s", who.c_str(), e.what());
    }
  });
}

}  // namespace topo_em
