// Base of the two topo_em rviz displays: State messages placed at the robot's pose at their stamp.
#pragma once

#ifndef Q_MOC_RUN
#include <cstddef>
#include <map>
#include <memory>
#include <mutex>
#include <string>

#include <OgreColourValue.h>
#include <rviz/ogre_helpers/ogre_vector.h>
#include <ros/ros.h>
#include <rviz/message_filter_display.h>

#include <deque>
#include <utility>
#include <vector>

#include <topo_em/Observation.h>
#include <topo_em/State.h>
#include <topo_em/TopoMap.h>

#include "topo_em/rviz/map_classifier.h"
#include "topo_em/rviz/palette.h"
#endif

namespace rviz {
class EnumProperty;
class RosTopicProperty;
class TfFrameProperty;
}  // namespace rviz

namespace topo_em {
namespace rviz_plugins {

// One colour registry per State topic, shared by every display of this rviz process that shows
// that topic, so the trajectory and the map draw a state in the same colour.
std::shared_ptr<StateColorRegistry> sharedColorRegistry(const std::string& state_topic);

// Receives topo_em/State, relabels it with the "Base Frame" property (when set), and lets it
// wait in rviz's tf2 message filter until fixed frame <- base frame is known at its stamp: live
// and on rosbag replay, no State is drawn at the origin or dropped for being early. Subclasses get
// each well-formed State with the robot's position then, in the GUI thread.
// Also subscribes to the TopoMap topic ("Map Topic"): each map's states and lineage go into the
// colour registry, so a state removed by a re-fit is drawn as its successor (palette.h); and to
// the Observation topic ("Observation Topic"): a State's observation (same stamp) lets the
// subclasses read it in today's map (map_classifier.h).
class StatePoseDisplay : public rviz::MessageFilterDisplay<topo_em::State> {
  Q_OBJECT
 public:
  StatePoseDisplay();
  ~StatePoseDisplay() override;

  void onInitialize() override;
  void reset() override;
  // Also logs each change of a status to Warn or Error (ROS_WARN / ROS_ERROR), so a headless run
  // can tell from the log that a display is unhappy. Thread-safe, like the base.
  void setStatus(rviz::StatusProperty::Level level, const QString& name, const QString& text) override;

 public:
  // An Observation's features (names shared between the messages of one feature set).
  struct Features {
    std::shared_ptr<const std::vector<std::string>> names;
    std::vector<double> values;  // NaN = missing
  };

 protected:
  // The Observation with the State's stamp, if it was received (it comes before the State,
  // which waits for tf), else null.
  std::shared_ptr<const Features> featuresOf(const topo_em::State& msg) const;
  // The state of the newest map that best explains f; false without a map or features.
  bool classifyInMap(const Features* f, std::uint32_t* id) const;

  // A well-formed State (belief non-empty, state_id among state_ids) and the position [m] of its
  // base frame in the fixed frame at its stamp. GUI thread.
  virtual void processState(const topo_em::State& msg, const Ogre::Vector3& position) = 0;
  // A TopoMap with unique state ids, after its states and lineage went into the registry.
  // GUI thread.
  virtual void processMap(const topo_em::TopoMap::ConstPtr& /*msg*/) {}
  // The map topic changed: the map of the old one is gone (and no longer classifies). GUI thread.
  virtual void clearMap() {}

  void subscribe() override;
  void unsubscribe() override;
  void processMessage(const topo_em::State::ConstPtr& msg) final;

  // The colour of state `id` in the chosen palette (grey when removed), shaded by `probability`
  // when `shade` is set.
  Ogre::ColourValue stateColor(std::uint32_t id, double probability, bool shade, float alpha) const;
  const StateColorRegistry& colorRegistry() const { return *colors_; }
  StateColorRegistry& colorRegistry() { return *colors_; }
  const Palette& palette() const { return palette_; }
  // Changes whenever any state's colour may have changed (registry or palette): re-colour then.
  std::uint64_t colorGeneration() const { return colors_->version() + palette_changes_; }
  // Rolls back the colour registry when rviz's clock jumped back (rosbag loop).
  void noteClock();

  rviz::TfFrameProperty* base_frame_property_;
  rviz::EnumProperty* palette_property_;
  rviz::RosTopicProperty* map_topic_property_;
  rviz::RosTopicProperty* observation_topic_property_;
  std::size_t maps_received_ = 0;
  std::size_t maps_rejected_ = 0;  // a state id twice
  bool last_map_rejected_ = false;  // the newest map was, so the one shown is older

 private Q_SLOTS:
  void updateBaseFrame();
  void updatePalette();
  void updateMapTopic();
  void updateObservationTopic();

 private:
  void onRawState(const topo_em::State::ConstPtr& msg);
  void onMap(const topo_em::TopoMap::ConstPtr& msg);
  void subscribeMap();
  void subscribeObservations();
  void onObservation(const topo_em::Observation::ConstPtr& msg);
  ros::Subscriber map_sub_;
  ros::Subscriber observation_sub_;
  std::deque<std::pair<ros::Time, std::shared_ptr<const Features>>> recent_;  // newest last
  std::shared_ptr<const std::vector<std::string>> last_names_;
  MapClassifier classifier_;
  void updateMessageStatus();

  ros::Subscriber state_sub_;
  std::shared_ptr<StateColorRegistry> colors_;
  std::string colors_key_;
  Palette palette_;
  std::uint64_t palette_changes_ = 0;

  std::size_t states_used_ = 0;
  std::size_t states_empty_ = 0;      // belief empty: the localizer had no map
  std::size_t states_malformed_ = 0;  // sizes disagree, state_id not in state_ids, bad numbers
  std::size_t pose_failures_ = 0;     // tf said yes, the frame manager then said no
  ros::WallTime last_status_update_;

  std::mutex status_log_mutex_;
  std::map<QString, rviz::StatusProperty::Level> logged_levels_;
};

}  // namespace rviz_plugins
}  // namespace topo_em
